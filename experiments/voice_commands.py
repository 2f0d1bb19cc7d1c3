"""Offline voice commands on synthetic speech: recognition per phrase, confusions, false commands.

Speech is espeak-ng's and flite's (:mod:`watchdemo.sim.speech`), each phrase in several voices and speeds, said
on its own with 0.8-1.6 s between phrases, over white, pink or babble noise at 20, 10 and 5 dB SNR
(in the recogniser's band), then recognised by :mod:`watchdemo.record.voice` from the 44 kHz track
as the watch streams it. Two disjoint sets:

- tuning: :data:`TUNING_VOICES` at 130, 160 and 190 wpm, seeds from 0: the confidence and the thresholds per pronunciation variant are fitted here;
- held out: :data:`HELD_OUT_VOICES` at 130, 160 and 190 wpm, seeds from 1000: the figures to report.

False commands are counted in non-command speech (espeak reading ordinary sentences, long and
short, :data:`SENTENCES`, with the same voices, noises and SNRs) and in noise alone, per 10 minutes.
Every utterance is decoded once with every threshold off, keeping its features; the confidence's
logistic regression is fitted on the tuning set's (:func:`fit_confidence`), every candidate is
rescored with it, and thresholds are applied afterwards exactly as :meth:`Recognizer.recognize`
applies them. The old rule, a threshold on the margin over the phone loop alone, is tuned and
reported beside it.

The keyphrase spotter (pocketsphinx ``kws``, the same phrases, one threshold for all, the best of
:data:`KWS_THRESHOLDS` on the tuning set) is measured on the same held-out audio for comparison.

Targets (issue): >= 97% recognised, <= 1 false command per 10 minutes.

    nice -n 15 .venv/bin/python experiments/voice_commands.py   # about 15 minutes on 2 busy cores
    .venv/bin/python experiments/voice_commands.py --quick    # one speed, less noise alone: a smoke run
    .venv/bin/python experiments/voice_commands.py --rescore  # refit and retune from the last run's candidates
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from watchdemo.record import voice  # noqa: E402
from watchdemo.record.protocol import AUDIO_SAMPLE_RATE_HZ  # noqa: E402
from watchdemo.sim.speech import NOISE_KINDS, Utterance, speech_track, synthesize  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

RESULTS = ROOT / "experiments" / "results" / "voice_commands.json"
#: Six espeak-ng voices and two of flite's each (flite's recorded speakers are nearer real speech).
TUNING_VOICES = ("en-us", "en-gb", "en-gb-scotland", "en-029", "en-us+f3", "en-gb+f2", "flite:awb", "flite:kal16")
HELD_OUT_VOICES = ("en-gb-x-rp", "en-us-nyc", "en-gb-x-gbclan", "en-gb-x-gbcwmd", "en-us+m3", "en-029+f4",
                   "flite:slt", "flite:rms")
SPEEDS_WPM = (130, 160, 190)
#: The tuning set's speeds, as the held-out set's: with one (160 wpm, 18 utterances of each phrase)
#: the confidence's phrase offsets and the per-phrase thresholds followed single utterances.
TUNING_SPEEDS_WPM = SPEEDS_WPM
SENTENCE_SPEED_WPM = 170
#: Seconds of each noise kind alone, at each SNR's level.
NOISE_ONLY_S = 30.0
SNRS_DB = (20.0, 10.0, 5.0)
#: Ordinary speech with no command in it: what a person says around a robot besides commands.
SENTENCES = (
    "I think the meeting was moved to thursday afternoon.",
    "Please put the cup on the table next to the window.",
    "We should get to the shop before it closes tonight.",
    "My brother bought a new car last week.",
    "Can you tell me what time the train leaves?",
    "The weather is nice today and I like walking in the park.",
    "Could you pass me the red box from the second shelf?",
    "That looks fine to me, let us try it once more.",
    "thank you", "good morning", "all right", "see you later", "where are my keys",
    "hello", "not yet", "maybe tomorrow", "one more time", "okay", "nice work", "be careful",
)
#: Thresholds of the keyphrase spotter tried on the tuning set.
KWS_THRESHOLDS = (1e-10, 1e-20, 1e-30)
#: Operating points: a false command costs this many missed ones when thresholds are tuned.
FALSE_COSTS = (20.0, 5.0, 2.0)
#: The operating point whose thresholds :data:`watchdemo.record.voice.THRESHOLDS` holds: the
#: thresholds tuned at this false cost on the whole tuning set, each raised by :data:`MODULE_RAISE`.
MODULE_FALSE_COST = 20.0
#: Thresholds tuned on a set see its few false commands one by one and shut each out, so their false
#: rate there says little of other speech: tuned at cost 20, 0.9 per 10 minutes on the tuning set,
#: 12.3 across its halves (:func:`cross_validated_curve`, which every run reports). The raise trades
#: commands heard for false ones along that curve; the issue's false target needs +1.75 there (48%
#: heard), the least cost there at false cost 20 is +1.0 (64%, 1.9), and with +1.0 the intervention's
#: people of seeds 100-119 placed 70% (61 of 86 commands acted on; six runs failed on a command
#: unheard three times, four of them "stop"), where +0.25 placed 95% (82 of 86; results
#: ``intervention_raise1.json`` and ``intervention_seeds100.json``, ``experiments/intervention.py
#: --seed 100``; both with utterances of 0.15 s at least, ``voice.MIN_UTTERANCE_S`` since). So +0.25,
#: chosen on those people; the intervention's figures come from seeds 200 on.
MODULE_RAISE = 0.25
#: Raises of every threshold at once, in log odds, whose figures :func:`cross_validated_curve` reports.
STRICTER_BY = tuple(0.25 * k for k in range(13))
#: L2 penalty of the confidence's logistic regression, on standardised features.
CONFIDENCE_L2 = 0.01
#: A phrase heard this close to a said one (either side of it) belongs to it.
MATCH_SLACK_S = 0.3


#: (seconds, utterances decoded) of each recognize call on a command or sentence track.
TIMING: list[tuple[float, int]] = []


@dataclasses.dataclass
class Track:
    """One stretch of benchmark audio: what was said in it and what the recogniser made of it."""

    said: list[Utterance]
    snr_db: float
    noise: str
    seconds: float
    candidates: list[voice.Heard]  # every decoded utterance, thresholds off
    kws: dict[float, list[tuple[str, float]]]


def layout(phrases: list[tuple[str, str, int]], rng: np.random.Generator, gap_s: tuple[float, float]) -> tuple[list[Utterance], float]:
    """Place (text, voice, speed) one after another with random gaps; returns them and the length."""
    said, t = [], 0.8
    for text, voice_name, speed in phrases:
        said.append(Utterance(t, text, voice_name, speed))
        t += len(synthesize(text, voice_name, speed)) / AUDIO_SAMPLE_RATE_HZ + rng.uniform(*gap_s)
    return said, t + 0.5


def make_tracks(voices: tuple[str, ...], speeds: tuple[int, ...], seed: int, commands: bool) -> list[tuple[list[Utterance], float, float, str, int]]:
    """Tracks of one set, per SNR and noise kind. Commands: every phrase, voice and speed at every SNR,
    the noise kind dealt out at random; sentences: each sentence and voice once, at one SNR."""
    rng = np.random.default_rng(seed)
    sentences = [(t, v, SENTENCE_SPEED_WPM) for t in SENTENCES for v in voices]
    tracks = []
    for number, snr in enumerate(SNRS_DB):
        items = [(t, v, s) for t in voice.PHRASES for v in voices for s in speeds] if commands else sentences[number :: len(SNRS_DB)]
        order = rng.permutation(len(items))
        for kind_number, kind in enumerate(NOISE_KINDS):
            chosen = [items[i] for i in order[kind_number :: len(NOISE_KINDS)]]
            said, seconds = layout(chosen, rng, (0.8, 1.6) if commands else (0.3, 1.2))
            tracks.append((said, seconds, snr, kind, seed + 10 * number + kind_number))
    return tracks


def recognise(tracks, recognizer: voice.Recognizer, with_kws: bool) -> list[Track]:
    out = []
    for said, seconds, snr, kind, seed in tracks:
        audio = speech_track(said, seconds, snr_db=snr, noise_kind=kind, seed=seed)
        samples = voice.to_16k(audio, AUDIO_SAMPLE_RATE_HZ)
        began = time.perf_counter()
        candidates = recognizer.recognize(samples)
        TIMING.append((time.perf_counter() - began, len(candidates)))
        kws = {th: keyphrase_spot(samples, th) for th in KWS_THRESHOLDS} if with_kws else {}
        out.append(Track(said, snr, kind, seconds, candidates, kws))
    return out


def noise_only(seconds: float, seed: int, recognizer: voice.Recognizer) -> list[Track]:
    """Each noise kind alone at each SNR's level (nothing said)."""
    tracks = []
    for number, snr in enumerate(SNRS_DB):
        for kind in NOISE_KINDS:
            samples = voice.to_16k(speech_track([], seconds, snr_db=snr, noise_kind=kind, seed=seed + number), AUDIO_SAMPLE_RATE_HZ)
            tracks.append(Track([], snr, kind, seconds, recognizer.recognize(samples), {th: keyphrase_spot(samples, th) for th in KWS_THRESHOLDS}))
    return tracks


def keyphrase_spot(samples_16k: np.ndarray, threshold: float) -> list[tuple[str, float]]:
    """pocketsphinx's keyphrase search over the whole track: (phrase, time) of each detection."""
    from pocketsphinx import Decoder, get_model_path

    model = get_model_path()
    with tempfile.NamedTemporaryFile("w", suffix=".kws", delete=False) as listing:
        listing.write("".join(f"{phrase} /{threshold:g}/\n" for phrase in voice.PHRASES))
    try:
        decoder = Decoder(hmm=os.path.join(model, "en-us", "en-us"), dict=os.path.join(model, "en-us", "cmudict-en-us.dict"),
                          kws=listing.name, loglevel="FATAL")
    finally:
        os.unlink(listing.name)
    found, block = [], voice.RATE_HZ // 10
    decoder.start_utt()
    for start in range(0, len(samples_16k), block):
        decoder.process_raw(samples_16k[start : start + block].tobytes())
        if decoder.hyp() is not None:
            found.append((decoder.hyp().hypstr.strip(), (start + block) / voice.RATE_HZ))
            decoder.end_utt()
            decoder.start_utt()
    decoder.end_utt()
    return found


def accepted(track: Track, thresholds: dict[str, float]) -> list[tuple[str, float, float]]:
    return [(h.phrase, h.start_s, h.end_s) for h in track.candidates if h.margin >= thresholds[h.variant]]


def heard(thresholds: dict[str, float]):
    """What the recogniser hears in a track with these thresholds."""
    return lambda track: accepted(track, thresholds)


def score(tracks: list[Track], heard_of) -> dict:
    """Per said phrase what was heard (the first phrase heard over it, or nothing), and extras."""
    confusion: dict[str, dict[str, int]] = {p: {} for p in voice.PHRASES}
    extra = 0
    by_snr: dict[str, list[int]] = {}
    by_noise: dict[str, list[int]] = {}
    by_synthesiser: dict[str, list[int]] = {}
    for track in tracks:
        heard = sorted(heard_of(track), key=lambda h: h[1])
        used = set()
        for u in track.said:
            end = u.t_s + len(synthesize(u.text, u.voice, u.speed_wpm)) / AUDIO_SAMPLE_RATE_HZ
            over = [i for i, h in enumerate(heard) if h[1] < end + MATCH_SLACK_S and h[2] > u.t_s - MATCH_SLACK_S and i not in used]
            used.update(over)
            got = heard[over[0]][0] if over else "nothing"
            extra += max(len(over) - 1, 0)
            confusion[u.text][got] = confusion[u.text].get(got, 0) + 1
            synthesiser = "flite" if u.voice.startswith("flite:") else "espeak-ng"
            for table, key in ((by_snr, f"{track.snr_db:g} dB"), (by_noise, track.noise), (by_synthesiser, synthesiser),
                               (by_snr, f"{synthesiser} {track.snr_db:g} dB")):
                table.setdefault(key, [0, 0])
                table[key][0] += got == u.text
                table[key][1] += 1
        extra += len(heard) - len(used)
    said = sum(sum(row.values()) for row in confusion.values())
    right = sum(row.get(p, 0) for p, row in confusion.items())
    return {
        "utterances": said,
        "recognised": round(right / max(said, 1), 4),
        "per_phrase": {p: round(row.get(p, 0) / max(sum(row.values()), 1), 4) for p, row in confusion.items()},
        "per_snr": {k: round(a / b, 4) for k, (a, b) in by_snr.items()},
        "per_noise": {k: round(a / b, 4) for k, (a, b) in by_noise.items()},
        "per_synthesiser": {k: round(a / b, 4) for k, (a, b) in by_synthesiser.items()},
        "wrong_phrase": sum(n for p, row in confusion.items() for q, n in row.items() if q not in (p, "nothing")),
        "extra_detections": extra,
        "confusion": confusion,
    }


def false_rate(tracks: list[Track], heard_of) -> dict:
    minutes = sum(t.seconds for t in tracks) / 60.0
    false = [h[0] for t in tracks for h in heard_of(t)]
    return {"minutes": round(minutes, 2), "false_commands": len(false), "per_10_min": round(10.0 * len(false) / max(minutes, 1e-9), 3),
            "phrases": {p: false.count(p) for p in sorted(set(false))}}


def tune(commands: list[Track], other: list[Track], false_cost: float) -> dict[str, float]:
    """Per pronunciation variant, the threshold that minimises its phrase's misses + ``false_cost`` x
    false commands on these tracks (each utterance decodes as one variant, so they tune apart).

    The thresholds tried lie on a 0.001 grid, just above each margin (and at the lowest), and are
    scored as they are stored: tried just above a margin and then rounded, a threshold could let
    through the very candidate it was chosen to shut out.
    """
    thresholds = {}
    for variant in voice.VARIANTS:
        phrase = voice.phrase_of(variant)
        margins = sorted({h.margin for t in commands + other for h in t.candidates if h.variant == variant and math.isfinite(h.margin)})
        grid = {round(math.floor(m * 1000) / 1000, 3) for m in margins[:1]}
        grid |= {round(math.floor(m * 1000) / 1000 + 0.001, 3) for m in margins}
        best = None
        for candidate in sorted(grid):
            trial = {**dict.fromkeys(voice.VARIANTS, math.inf), variant: candidate}
            result = score(commands, heard(trial))
            misses = sum(n for q, n in result["confusion"][phrase].items() if q != phrase)
            false = result["extra_detections"] + sum(len(accepted(t, trial)) for t in other)
            false += sum(row.get(phrase, 0) for p, row in result["confusion"].items() if p != phrase)
            cost = misses + false_cost * false
            if best is None or cost < best[0]:
                best = (cost, candidate)
        thresholds[variant] = best[1] if best is not None else 0.0
    return thresholds


def is_right(track: Track, heard: voice.Heard) -> bool:
    """Whether a decoded utterance is a said phrase, said there."""
    for u in track.said:
        end = u.t_s + len(synthesize(u.text, u.voice, u.speed_wpm)) / AUDIO_SAMPLE_RATE_HZ
        if heard.start_s < end + MATCH_SLACK_S and heard.end_s > u.t_s - MATCH_SLACK_S:
            return u.text == heard.phrase
    return False


def features(heard: voice.Heard, expected: dict[str, float]) -> list[float]:
    """The candidate's :data:`voice.FEATURES`, its length deviation against ``expected`` frames."""
    f = list(heard.features)
    f[2] = abs(math.log(max(heard.end_s - heard.start_s, voice.FRAME_S) / voice.FRAME_S / expected[heard.phrase]))
    return f


def fit_confidence(commands: list[Track], other: list[Track]) -> dict:
    """Logistic regression of right vs not on the candidates' features, tuning set, L2 on standardised ones.

    Returns the numbers :data:`voice.CONFIDENCE_WEIGHTS`, :data:`voice.CONFIDENCE_BIAS` and
    :data:`voice.EXPECTED_FRAMES` hold.
    """
    frames: dict[str, list[float]] = {}
    for t in commands:
        for h in t.candidates:
            if is_right(t, h):
                frames.setdefault(h.phrase, []).append(round((h.end_s - h.start_s) / voice.FRAME_S))
    expected = {p: float(np.median(frames[p])) if p in frames else voice.EXPECTED_FRAMES[p] for p in voice.PHRASES}
    rows = [(t, h) for t in commands + other for h in t.candidates if h.features]
    x = np.array([features(h, expected) + [1.0 * (h.variant == v) for v in voice.VARIANTS] for _, h in rows])
    y = np.array([1.0 * (t in commands and is_right(t, h)) for t, h in rows])
    n = len(voice.FEATURES)
    mu, sd = x.mean(0), x.std(0) + 1e-9
    mu[n:], sd[n:] = 0.0, 1.0
    # Standardised features and the variants' offsets are penalised, the common intercept is not: a
    # variant that no other speech decodes as would otherwise get an offset without bound.
    z = np.hstack([(x - mu) / sd, np.ones((len(x), 1))])

    def loss(w):
        s = z @ w
        return np.sum(np.logaddexp(0, s) - y * s) / len(y) + CONFIDENCE_L2 * np.sum(w[:-1] ** 2)

    def grad(w):
        g = z.T @ (1 / (1 + np.exp(-(z @ w))) - y) / len(y)
        g[:-1] += 2 * CONFIDENCE_L2 * w[:-1]
        return g

    fitted = minimize(loss, np.zeros(z.shape[1]), jac=grad, method="L-BFGS-B").x
    w = fitted[:-1] / sd
    bias = fitted[-1] - float(np.sum(w * mu))
    return {"weights": [round(float(v), 3) for v in w[:n]],
            "bias": {v: round(float(bias + w[n + i]), 3) for i, v in enumerate(voice.VARIANTS)}, "expected_frames": expected}


def rescore(tracks: list[Track], fitted: dict) -> None:
    """Replace each candidate's confidence with the fitted model's (thresholds are tuned on these)."""
    for t in tracks:
        t.candidates = [dataclasses.replace(h, margin=fitted["bias"][h.variant] + sum(
            w * f for w, f in zip(fitted["weights"], features(h, fitted["expected_frames"])))) if h.features else h for h in t.candidates]


def raised(thresholds: dict[str, float], by: float) -> dict[str, float]:
    return {variant: round(value + by, 3) for variant, value in thresholds.items()}


def cross_validated_curve(commands: list[Track], other: list[Track], false_cost: float) -> list[dict]:
    """Commands heard and false ones, per raise of :data:`STRICTER_BY`, on tracks the thresholds were
    not tuned on: the tuning tracks in two halves (every other track, so each half has every SNR and
    noise), thresholds tuned at ``false_cost`` on one half, raised, and scored on the other, both
    ways, pooled; ``cost`` is misses + ``false_cost`` x false commands."""
    halves = [(commands[k::2], other[k::2]) for k in (0, 1)]
    tuned = [tune(*half, false_cost) for half in halves]
    said = sum(len(t.said) for t in commands)
    minutes = sum(t.seconds for t in other) / 60.0
    curve = []
    for by in STRICTER_BY:
        trials = [(halves[1 - k], heard(raised(tuned[k], by))) for k in (0, 1)]
        right = sum(score(half[0], rule)["confusion"][p].get(p, 0) for half, rule in trials for p in voice.PHRASES)
        false = sum(false_rate(half[1], rule)["false_commands"] for half, rule in trials)
        curve.append({"raise": by, "recognised": round(right / said, 4), "false_per_10_min": round(10.0 * false / minutes, 3),
                      "cost": said - right + false_cost * false})
    return curve


def stored_tracks(stored: dict, name: str, voices, speeds, seed: int) -> tuple[list[Track], list[Track]]:
    """A set's tracks as a full run decoded them: what was said laid out again (deterministic), the
    candidates (thresholds off) and their features read back from that run's results."""
    def rebuilt(candidates):
        return [voice.Heard(v, a, b, m, tuple(f)) for v, a, b, m, f in candidates]

    commands, sentences = make_tracks(voices, speeds, seed, True), make_tracks(voices, speeds, seed + 500, False)
    candidates = stored[name]["candidates"]
    tracks = [Track(said, snr, kind, seconds, rebuilt(c), {})
              for (said, seconds, snr, kind, _), c in zip(commands + sentences, candidates)]
    noise = [Track([], snr, kind, NOISE_ONLY_S, rebuilt(c), {})
             for (snr, kind), c in zip([(snr, kind) for snr in SNRS_DB for kind in NOISE_KINDS], candidates[len(tracks):])]
    return tracks[: len(commands)], tracks[len(commands) :] + noise


def kws_heard(threshold: float):
    def heard_of(track: Track):
        return [(p, t - 0.5, t) for p, t in track.kws.get(threshold, [])]
    return heard_of


def markdown(name: str, result: dict) -> str:
    heard = list(voice.PHRASES) + ["nothing"]
    lines = [f"### {name}: {100 * result['recognised']:.1f}% of {result['utterances']} recognised", "",
             "| said \\ heard | " + " | ".join(heard) + " |", "|---" * (len(heard) + 1) + "|"]
    for phrase, row in result["confusion"].items():
        lines.append(f"| {phrase} | " + " | ".join(str(row.get(h, 0)) for h in heard) + " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="one speed per set: a smoke run, not the figures")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--rescore", action="store_true",
                        help="refit and retune from the candidates a full run stored in --out, without decoding")
    args = parser.parse_args()
    held_out_speeds = (160,) if args.quick else SPEEDS_WPM
    tuning_speeds = (160,) if args.quick else TUNING_SPEEDS_WPM
    off = dict.fromkeys(voice.VARIANTS, -math.inf)
    began = time.perf_counter()
    sets = {}
    stored = json.loads(args.out.read_text()) if args.rescore else None
    recognizer = None if args.rescore else voice.Recognizer(thresholds=off)
    for name, voices, speeds, seed in (("tuning", TUNING_VOICES, tuning_speeds, 0), ("held_out", HELD_OUT_VOICES, held_out_speeds, 1000)):
        if stored is not None:
            sets[name] = stored_tracks(stored, name, voices, speeds, seed)
            continue
        commands = recognise(make_tracks(voices, speeds, seed, True), recognizer, with_kws=True)
        other = recognise(make_tracks(voices, speeds, seed + 500, False), recognizer, with_kws=True)
        other += noise_only(NOISE_ONLY_S / 3 if args.quick else NOISE_ONLY_S, seed + 700, recognizer)
        for track in commands + other:  # as stored, so that --rescore refits exactly this
            track.candidates = [dataclasses.replace(h, features=tuple(round(f, 3) for f in h.features)) for h in track.candidates]
        sets[name] = (commands, other)
        print(f"{name}: decoded in {time.perf_counter() - began:.0f} s", file=sys.stderr, flush=True)

    # Margin over the phone loop alone (the first feature), the old rejection, for comparison.
    phone_only = {name: [dataclasses.replace(t, candidates=[dataclasses.replace(h, margin=h.features[0]) if h.features else h
                                                            for h in t.candidates]) for t in commands + other]
                  for name, (commands, other) in sets.items()}
    phone_tuned = tune(phone_only["tuning"][: len(sets["tuning"][0])], phone_only["tuning"][len(sets["tuning"][0]) :], MODULE_FALSE_COST)
    fitted = fit_confidence(*sets["tuning"])
    for commands, other in sets.values():
        rescore(commands + other, fitted)
    tuned = {cost: tune(*sets["tuning"], cost) for cost in FALSE_COSTS}
    cross_validated = cross_validated_curve(*sets["tuning"], MODULE_FALSE_COST)
    module_thresholds = raised(tuned[MODULE_FALSE_COST], MODULE_RAISE)
    kws_best = None if stored else min(
        KWS_THRESHOLDS, key=lambda th: (1 - score(sets["tuning"][0], kws_heard(th))["recognised"])
        + FALSE_COSTS[0] * false_rate(sets["tuning"][1], kws_heard(th))["per_10_min"] / 100)  # nothing to spot when rescoring
    module_fit = {"weights": list(voice.CONFIDENCE_WEIGHTS), "bias": voice.CONFIDENCE_BIAS, "expected_frames": voice.EXPECTED_FRAMES}
    report: dict = {"confidence": fitted, "module_confidence_up_to_date": fitted == module_fit,
                    "thresholds": {str(cost): t for cost, t in tuned.items()}, "module_thresholds": voice.THRESHOLDS,
                    "module_false_cost": MODULE_FALSE_COST, "module_raise": MODULE_RAISE,
                    "raises_cross_validated": cross_validated,
                    "module_thresholds_fitted": module_thresholds,
                    "module_thresholds_up_to_date": module_thresholds == voice.THRESHOLDS,
                    "voices": {"tuning": TUNING_VOICES, "held_out": HELD_OUT_VOICES},
                    "speeds_wpm": {"tuning": tuning_speeds, "held_out": held_out_speeds},
                    "snr_db": SNRS_DB, "noise": NOISE_KINDS, "quick": args.quick}
    for name, (commands, other) in sets.items():
        report[name] = {f"grammar_false_cost_{cost:g}": {**score(commands, heard(t)), "false": false_rate(other, heard(t))}
                        for cost, t in tuned.items()}
        report[name]["grammar_module"] = {**score(commands, heard(module_thresholds)),
                                          "false": false_rate(other, heard(module_thresholds))}
        n_commands = len(commands)
        phone = phone_only[name]
        report[name].update({
            f"phone_loop_margin_false_cost_{MODULE_FALSE_COST:g}": {"thresholds": phone_tuned, **score(phone[:n_commands], heard(phone_tuned)),
                                               "false": false_rate(phone[n_commands:], heard(phone_tuned))},
            # Every utterance's best phrase, nothing rejected: the ceiling any threshold can reach.
            "grammar_no_rejection": {**score(commands, heard(off)), "false": false_rate(other, heard(off))},
            "keyphrase_spotting": stored[name]["keyphrase_spotting"] if stored else {
                "threshold": kws_best, **score(commands, kws_heard(kws_best)), "false": false_rate(other, kws_heard(kws_best))},
        })
        # What was decoded, thresholds off, so that other operating points can be read off without decoding.
        report[name]["candidates"] = [[[h.variant, round(h.start_s, 2), round(h.end_s, 2), round(h.margin, 3) if math.isfinite(h.margin) else 1e9,
                                        [round(f, 3) for f in h.features]]
                                       for h in t.candidates] for t in commands + other]
    report["seconds"] = stored["seconds"] if stored else round(time.perf_counter() - began, 1)
    # Wall time of recognize() (cutting, denoising, decoding) per decoded utterance.
    report["ms_per_utterance"] = stored["ms_per_utterance"] if stored else round(
        1000 * sum(t for t, _ in TIMING) / max(sum(n for _, n in TIMING), 1), 1)
    methods = ["grammar_module"] + [f"grammar_false_cost_{cost:g}" for cost in FALSE_COSTS] + [f"phone_loop_margin_false_cost_{MODULE_FALSE_COST:g}", "grammar_no_rejection", "keyphrase_spotting"]
    for name in sets:
        for method in methods:
            r = report[name][method]
            print(f"{name:>8} {method:<24} recognised {100 * r['recognised']:5.1f}% of {r['utterances']}  "
                  f"per SNR {r['per_snr']}  per noise {r['per_noise']}  per synthesiser {r['per_synthesiser']}  wrong phrase {r['wrong_phrase']}  "
                  f"false {r['false']['per_10_min']:.2f}/10 min ({r['false']['false_commands']} in {r['false']['minutes']:.1f} min)")
    module = "grammar_module"
    print(f"recognize(): {report['ms_per_utterance']} ms per decoded utterance")
    print("per phrase, held out, the module's operating point:", report["held_out"][module]["per_phrase"])
    print(markdown(f"held out, {module}", report["held_out"][module]))
    print("thresholds by false cost:", tuned)
    print("raises cross-validated on the tuning tracks:", *(f"{c['raise']:g}: {100 * c['recognised']:.1f}% heard, "
          f"{c['false_per_10_min']:.2f} false/10 min" for c in cross_validated), sep="\n  ")
    print(f"the module's: cost {MODULE_FALSE_COST:g}'s raised by {MODULE_RAISE}:", module_thresholds,
          "(module's up to date)" if report["module_thresholds_up_to_date"] else "(module's differ)")
    print("confidence fitted:", fitted, "(module's up to date)" if report["module_confidence_up_to_date"] else "(module's differ)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    args.out.with_suffix(".md").write_text(
        "\n\n".join(markdown(f"{name}, {method}", report[name][method]) for name in sets for method in methods) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
