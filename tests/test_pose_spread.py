"""The calibrated spread: the difficulty fit, the conformal scale, the model file and both inference paths."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from watchdemo.pose.calibration import calibrate
from watchdemo.pose.spread import (
    Difficulty,
    SpreadModel,
    conformal_scale,
    difficulty_feature_names,
    difficulty_features,
    fit_difficulty,
)
from watchdemo.sim.virtual_session import make_session

torch.set_num_threads(1)


def test_fit_difficulty_recovers_a_log_linear_mean_error():
    rng = np.random.default_rng(0)
    features = rng.normal([1.0, -2.0, 0.0], [0.5, 2.0, 1.0], (40_000, 3))
    expected = np.exp(-3.0 + features @ [0.4, -0.1, 0.0])
    error = expected * rng.gamma(4.0, 0.25, len(features))  # mean 1 about the expected error
    fitted = fit_difficulty(features, error, ("a", "b", "c"))
    np.testing.assert_allclose(fitted.weights / fitted.std, [0.4, -0.1, 0.0], atol=0.01)
    np.testing.assert_allclose(fitted.expected_error(features), expected, rtol=0.05)


def test_conformal_scale_makes_the_90_percent_region_hold_90_percent():
    rng = np.random.default_rng(1)
    z2 = ((rng.normal(0.0, 3.0, (20_000, 3))) ** 2).sum(axis=1)  # truths 3x wider than the unit spread
    assert conformal_scale(z2) == pytest.approx(3.0, rel=0.03)


def test_spread_model_survives_plain_json_and_old_files_keep_their_scalar():
    rng = np.random.default_rng(2)
    names = difficulty_feature_names(16)
    n = len(names)
    model = SpreadModel(2.0, Difficulty(rng.normal(size=n), rng.uniform(0.5, 2, n), rng.normal(0, 0.1, n), -3.0, names))
    again = SpreadModel.from_metadata({"spread_model": json.loads(json.dumps(model.to_metadata()))}, 16)
    features = rng.normal(size=(5, n))
    np.testing.assert_allclose(again.difficulty.expected_error(features), model.difficulty.expected_error(features))
    assert again.scale == 2.0
    assert SpreadModel.from_metadata({"spread_scale": 2.5}, 16) == SpreadModel(2.5)
    assert SpreadModel.from_metadata({}, 16) == SpreadModel(1.0)
    renamed = model.to_metadata()
    renamed["difficulty"]["features"] = ["other"] * n
    with pytest.raises(ValueError, match="difficulty features.*calibrate_spread"):
        SpreadModel.from_metadata({"spread_model": renamed}, 16)
    with pytest.raises(ValueError, match="difficulty features"):  # fitted for a network of another width
        SpreadModel.from_metadata({"spread_model": model.to_metadata()}, 32)


def test_shipped_spread_is_adaptive_and_set_to_scale_times_g(predictor):
    spread = predictor.spread
    assert spread.difficulty is not None and spread.scale > 1.0
    session = make_session(seconds=4, seed=33)
    lengths = (session.subject.upper_arm_m, session.subject.lower_arm_m)
    calibration = calibrate(session.fields)
    result = predictor.predict_session(session.fields, *lengths, mc_samples=30, calibration=calibration)
    inputs = predictor.features(session.fields, *lengths, calibration)
    raw = _unwidened(result)
    n = len(inputs)
    motion, trunk = predictor.difficulty_context(inputs, np.zeros(n, dtype=int), *lengths, np.arange(n))
    expected = spread.scale * spread.difficulty.expected_error(
        difficulty_features(inputs, np.full(n, lengths[0]), np.full(n, lengths[1]), raw, motion, trunk.numpy())
    )
    np.testing.assert_allclose(result.wrist_spread, expected, rtol=1e-4)
    assert np.ptp(result.spread_factor) > 0.5  # the factor changes from estimate to estimate


def test_streaming_uses_the_same_spread_as_offline(predictor):
    session = make_session(seconds=4, seed=34)
    lengths = (session.subject.upper_arm_m, session.subject.lower_arm_m)
    calibration = calibrate(session.fields)
    offline = predictor.predict_session(session.fields, *lengths, mc_samples=60, calibration=calibration)
    stream = predictor.stream(*lengths, mc_samples=60, calibration=calibration)
    online = np.concatenate([stream.push(row).wrist_spread for row in session.fields])
    # Fresh dropout masks per streamed datagram, yet the spread is set by the estimated error, whose
    # inputs (the motion check carried from datagram to datagram among them) streaming computes as
    # one pass does: row by row within a few percent (a motion check restarted at every datagram
    # would halve it).
    ratio = online / offline.wrist_spread
    assert 0.9 < np.percentile(ratio, 5) and np.percentile(ratio, 95) < 1.1


def _unwidened(result):
    """The raw MC summary of a calibrated result: its standard deviations over the factor."""
    factor = result.spread_factor[:, None]
    return dataclasses.replace(result, wrist_std=result.wrist_std / factor, elbow_std=result.elbow_std / factor)


def test_a_model_file_whose_spread_model_names_other_features_is_one_clear_error(predictor, tmp_path):
    from watchdemo.core.errors import UserError
    from watchdemo.pose.inference import PosePredictor

    metadata = {**predictor.metadata, "spread_model": {**predictor.metadata["spread_model"]}}
    metadata["spread_model"]["difficulty"] = {**metadata["spread_model"]["difficulty"], "features": ["something_else"]}
    predictor.model.save(tmp_path / "m.pt", metadata)
    with pytest.raises(UserError, match="not a usable pose model.*other difficulty features"):
        PosePredictor.load(tmp_path / "m.pt")
