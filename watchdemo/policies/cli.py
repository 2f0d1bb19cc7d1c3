"""Subcommands of the policies stage: ``train``, ``eval``, ``compare`` and ``convert``.

Nothing heavy is imported here: torch, MuJoCo and imitation load inside the handlers.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from watchdemo.core.cli_options import positive_int
from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_write_json, atomic_write_text

#: ``watchdemo train`` options that map one to one onto :class:`TrainConfig` fields.
_CONFIG_OPTIONS = (
    "algo", "timesteps", "seed", "task_weight", "task_axes", "task_clearance", "collision_penalty", "success_bonus",
    "warm_start_epochs", "relabel", "normalize",
    "bc_epochs", "promp_weights", "n_envs", "vec_env", "train_goals", "train_perturb", "checkpoint_every",
    "select_best",
)


def _share(text: str) -> float:
    """argparse type: a share in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a share between 0 and 1")
    return value


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``train``, ``eval``, ``compare`` and ``convert`` to ``subparsers``."""
    _register_train(subparsers)
    _register_eval(subparsers)
    _register_compare(subparsers)
    _register_convert(subparsers)


def _register_train(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train a shelf-placement policy from demos (GAIL, BC, ProMP) or a baseline (PPO, scripted)",
        description=(
            "Train a policy that places the cube at any shelf goal. --algo gail (default) is GAIL with a "
            "PPO generator; bc is behaviour cloning; promp fits a probabilistic movement primitive to the "
            "demos' tool paths and, in each episode, conditions it on the start and goal and follows it "
            "(promp.json holds it); ppo is PPO on the dense task term alone (no demos); "
            "scripted saves the via-point expert as a run. The run folder gets the policy as tensors and "
            "JSON, no pickle, so loading it runs no code (policy.pt: the SB3 policy's state dict; "
            "policy.json: how to rebuild it; normalizer.json: the observation statistics), config.json "
            "(every setting and the demos' hash), checkpoints and TensorBoard logs (tensorboard --logdir "
            "RUN/tb). Every file is written atomically, and checkpoints are taken between rounds: a run that was "
            "killed (even with SIGKILL) continues with --resume from its last checkpoint and ends where it would "
            "have. Unset options take the defaults of watchdemo.policies.config.TrainConfig."
        ),
    )
    parser.add_argument("--demos", help="demos folder from 'watchdemo demos build', or a built-in set: "
                        "'scripted' (via-point expert) or 'virtual' (the virtual human's true wrist paths)")
    parser.add_argument("--algo", choices=("gail", "bc", "ppo", "promp", "scripted"), help="learner (default gail)")
    parser.add_argument("--out", required=True, type=Path, help="run folder to write")
    parser.add_argument("--timesteps", type=positive_int, help="env steps of GAIL/PPO training (default 600000)")
    parser.add_argument("--seed", type=int, help="random seed (default 0)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint, "
                        "with its own settings (and its demos, unless --demos is given); --timesteps sets a new budget")
    aids = parser.add_argument_group("aids for GAIL from few demos (each can be switched off)")
    aids.add_argument("--task-weight", type=float, help="weight w of the dense task term -w*|cube-goal| (m) added "
                      "to the generator's reward each step; 0 = plain GAIL (default 3)")
    aids.add_argument("--task-axes", choices=("xy", "xyz"), help="distance the task term measures: xyz (default) or "
                      "xy = horizontal only, the board sets the height")
    aids.add_argument("--task-clearance", type=float, help="height (m) above the goal the task term pulls the held "
                      "cube to, so it slides in clear of the board; 0 = the goal itself (default 0.008)")
    aids.add_argument("--collision-penalty", type=float, help="reward subtracted when the arm or cube first strikes "
                      "the shelf; 0 = none (default 10)")
    aids.add_argument("--success-bonus", type=float, help="reward added at the end of a successful episode; "
                      "0 = none (default 10)")
    aids.add_argument("--warm-start-epochs", type=int, help="behaviour-cloning epochs before GAIL; 0 = none (default 50)")
    aids.add_argument("--relabel", choices=("none", "hindsight", "shift", "hindsight+shift"),
                      help="goal relabelling of the demos: hindsight = goal where the cube came to rest; "
                      "shift = replayed copies bent towards shifted goals (default shift)")
    aids.add_argument("--normalize", action=argparse.BooleanOptionalAction,
                      help="normalise the policy's and discriminator's observations (default on)")
    more = parser.add_argument_group("other settings")
    more.add_argument("--bc-epochs", type=positive_int, help="epochs of --algo bc (default 100)")
    more.add_argument("--promp-weights", type=positive_int, help="basis functions per axis of --algo promp (default 10)")
    more.add_argument("--n-envs", type=positive_int, help="parallel training envs (default 8)")
    more.add_argument("--vec-env", choices=("dummy", "subproc"), help="envs in this process (SB3 DummyVecEnv) or one "
                      "process each (SubprocVecEnv); same results either way. Default dummy: on a 2-core machine one "
                      "process steps 2 envs faster than two, and GAIL trains faster (experiments/bench_vec_env.py)")
    more.add_argument("--train-goals", help="goal set the training envs draw from (default uniform:1000)")
    more.add_argument("--train-perturb", type=_share, metavar="SHARE",
                      help="share of training episodes run perturbed (action noise, moved starts), so the policy "
                      "learns to recover (default 0.5)")
    more.add_argument("--checkpoint-every", type=positive_int, metavar="STEPS",
                      help="env steps between checkpoints, taken between rounds: what a kill can lose and "
                      "--resume continues from (default 50000)")
    more.add_argument("--select-best", action=argparse.BooleanOptionalAction,
                      help="score every checkpoint on validation goals of its own (uniform:100, goal seed 7, clean "
                      "and perturbed) and keep the best as the run's policy (GAIL and PPO; default on)")
    parser.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    from watchdemo.policies.config import TrainConfig
    from watchdemo.policies.demos import load_demonstrations
    from watchdemo.policies.runs import read_run
    from watchdemo.policies.train import LEARNERS, train

    if args.resume:
        saved = read_run(args.out)
        source = args.demos or saved["demos"]["source"]
        config = TrainConfig.from_dict(saved["config"])
    else:
        config = TrainConfig(**{k: getattr(args, k) for k in _CONFIG_OPTIONS if getattr(args, k) is not None})
        source = args.demos
    demos = load_demonstrations(source) if source and LEARNERS[config.algo].needs_demos else None
    summary = train(config, demos, args.out, resume=args.resume, timesteps=args.timesteps)
    if config.algo == "scripted":
        print(f"saved the scripted via-point expert as run {args.out}")
    elif summary.get("steps_per_second"):
        print(f"trained {config.algo} to {summary['timesteps']} steps in {summary['seconds']:.0f} s "
              f"({summary['steps_per_second']:.0f} steps/s): {args.out}")
    else:
        print(f"trained {config.algo} in {summary['seconds']:.0f} s: {args.out}")
    if summary.get("selected"):
        best = summary["selected"]
        print(f"kept the checkpoint at {best['timesteps']} steps, the best on the validation goals: "
              f"{best['clean']:.0%} placed, {best['perturbed']:.0%} perturbed (every score: {args.out}/selection.json)")
    return 0


#: Goals evaluated when none are chosen.
DEFAULT_GOALS = "uniform:50"


def add_goal_options(parser: argparse.ArgumentParser) -> None:
    """The options that choose the goals and the setting of an evaluation (``eval``, ``compare``)."""
    goals = parser.add_argument_group("goals and setting")
    goals.add_argument("--goals", metavar="SET", help="demo, between, uniform:N or a FILE.csv of goals, one x,y,z "
                       f"a line in metres (default {DEFAULT_GOALS}, unless --goal is given)")
    goals.add_argument("--goal", action="append", default=[], metavar="X,Y,Z",
                       help="a goal of your own, metres, env world frame (repeatable; added to --goals)")
    goals.add_argument("--goal-seed", type=int, default=0, help="seed of the uniform:N draw (default 0)")
    goals.add_argument("--perturb", action="store_true",
                       help="add action noise (std 0.1 of full speed, 5 mm per step) and start jitter (up to 5 cm per axis)")
    goals.add_argument("--seed", type=int, default=0, help="reset seed of the first goal's episode (default 0)")
    goals.add_argument("--demos", help="demos to measure dtw_demos against: a demos folder or scripted/virtual "
                       "(default: each run's own)")


def chosen_goals(args: argparse.Namespace) -> tuple[np.ndarray, str]:
    """The goals of ``--goals`` and every ``--goal``, and a name for them (parts joined by "+").

    Raises:
        UserError: a set is unknown, or a goal is not three numbers on a reachable board.
    """
    from watchdemo.envs.goals import goal_set, parse_goal, require_on_board

    specs = [args.goals] if args.goals else ([] if args.goal else [DEFAULT_GOALS])
    parts = [goal_set(spec, seed=args.goal_seed) for spec in specs]
    names = list(specs)
    if args.goal:
        parts.append(np.array([require_on_board(parse_goal(text), f"--goal {text}") for text in args.goal]))
        names.append(f"{len(args.goal)} given goal{'s' * (len(args.goal) > 1)}")
    return np.vstack(parts), "+".join(names)


def _register_eval(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="evaluate a trained run on shelf goals: success, placement error, collisions, human-likeness; "
        "write every episode for Foxglove",
        description=(
            "Run a policy once per goal and report the success rate (placed within 2 cm, at rest, without "
            "striking the shelf), placement error (median and mean), collision rate, path length, jerk, "
            "human-likeness and where on the shelf it succeeds. Human-likeness: dtw_demos is the DTW distance "
            "(cm) of its tool paths to the nearest demo moved onto the same start and goal; dtw_virtual, to the "
            "virtual person's own path to the goal, where the virtual person made the demos (dtw: that figure "
            "always, as before). Goals: a named set, a goal file, and/or --goal points; a goal off the shelf's "
            "boards is refused. --out writes every episode: trajectories.csv (one row per goal and step), "
            "trajectories.mcap (Foxglove SceneUpdates on /eval/scene: open it in Foxglove and scrub) and "
            "summary.json. The run is read from tensors and JSON only, never unpickled; runs saved by older "
            "versions (policy.zip, vecnormalize.pkl) are refused: convert your own with 'watchdemo convert RUN'."
        ),
    )
    parser.add_argument("--policy", required=True, type=Path, help="run folder from 'watchdemo train'")
    add_goal_options(parser)
    output = parser.add_argument_group("output")
    output.add_argument("--out", type=Path, metavar="DIR", help="folder for every episode: trajectories.csv, "
                        "trajectories.mcap and summary.json")
    output.add_argument("--videos", action="store_true", help="with --out: one GIF per goal, DIR/videos/goal_NNN.gif")
    output.add_argument("--export", action="append", default=[], choices=("minari", "lerobot"),
                        help="with --out: the episodes also as a Minari dataset (DIR/minari) or in the LeRobot v2.1 "
                        "layout (DIR/lerobot); repeatable")
    output.add_argument("--plots", type=Path, help="folder for paths.png (demos red, policy green), errors.png "
                        "and regions.png (success by region of the shelf)")
    output.add_argument("--video", type=Path, help="GIF of the policy placing cubes on the first 4 goals")
    output.add_argument("--json", action="store_true", help="print the summary as one JSON line, last")
    parser.set_defaults(func=_eval)


def _eval(args: argparse.Namespace) -> int:
    if args.video is not None or args.videos:
        os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo loads: render offscreen
    if (args.videos or args.export) and args.out is None:
        raise UserError("--videos and --export write into the --out folder: give --out DIR")
    from watchdemo.policies.evaluate import evaluate

    goals, label = chosen_goals(args)  # a bad goal fails here, before any loading
    evaluation = evaluate(args.policy, goals, perturb=args.perturb, seed=args.seed, demos=args.demos, label=label)
    summary = evaluation.summary()
    print(format_summary(summary))
    if args.out is not None:
        from watchdemo.policies.rollouts import export_rollouts, write_rollouts

        for path in write_rollouts(evaluation, args.out):
            print(f"wrote {path}")
        for fmt in dict.fromkeys(args.export):
            print(f"wrote {export_rollouts(evaluation, fmt, args.out)}")
    if args.plots is not None:
        for path in write_plots(evaluation, args.plots):
            print(f"wrote {path}")
    if args.video is not None or args.videos:
        from watchdemo.policies.video import VIDEO_GOALS, record_video, record_videos

        if args.video is not None:
            print(f"wrote {record_video(args.policy, goals[:VIDEO_GOALS], args.video, perturb=args.perturb, seed=args.seed)}")
        if args.videos:
            folder = record_videos(args.policy, goals, args.out / "videos", perturb=args.perturb, seed=args.seed)
            print(f"wrote {len(goals)} videos into {folder}")
    if args.json:
        print(json.dumps(summary))
    return 0


def format_summary(summary: dict) -> str:
    """One readable line of an evaluation summary."""
    setting = " perturbed" if summary["perturb"] else ""
    if summary["dtw_demos"] is None:
        likeness = "no demos to measure human-likeness against"
    else:
        likeness = f"DTW to demos {summary['dtw_demos']:.1f} cm"
    if summary["dtw_virtual"] is not None:
        likeness += f", to the virtual person {summary['dtw_virtual']:.1f} cm"
    hull = ""
    if summary["n_outside_hull"]:
        hull = (f"; {summary['n_outside_hull']} goals outside the demos' hull, "
                f"{summary['success_rate_outside_hull']:.0%} placed")
    return (
        f"{summary['algo']} on {summary['goals']}{setting}: {summary['success_rate']:.0%} placed of "
        f"{summary['n_goals']}, placement error median {summary['placement_error_cm_median']:.2f} cm "
        f"(mean {summary['placement_error_cm_mean']:.2f}), collisions {summary['collision_rate']:.0%}, "
        f"path {summary['path_length_m_mean']:.2f} m, jerk {summary['jerk_mean']:.1f} m/s^3, {likeness}{hull}"
    )


def write_plots(evaluation, folder: Path) -> list[Path]:
    """Write ``paths.png`` (with the evaluation's reference demos in red), ``errors.png`` and
    ``regions.png`` into ``folder``; return their paths."""
    from watchdemo.policies.plots import errors_figure, paths_figure, regions_figure
    from watchdemo.policies.rollouts import make_folder

    make_folder(folder, "plots")
    demos = [] if evaluation.reference is None else list(evaluation.reference.paths)
    return [
        paths_figure(evaluation, demos, folder / "paths.png"),
        errors_figure(evaluation, folder / "errors.png"),
        regions_figure(evaluation, folder / "regions.png"),
    ]


def _register_compare(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="evaluate several runs on the same goals and print one table: success, error, collisions, DTW, path, jerk",
        description=(
            "Evaluate every RUN on the same goals in the same setting (as 'watchdemo eval' does each) and print "
            "one table: success rate, median placement error, collision rate, DTW to the demos and to the "
            "virtual person (where it made the demos), path length and jerk. Writes OUT/compare.md (the table "
            "in Markdown), OUT/compare.png (a bar chart per figure) and OUT/compare.json (every run's summary). "
            "Give --demos to measure every run's DTW against the same demos."
        ),
    )
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run folders from 'watchdemo train'")
    add_goal_options(parser)
    parser.add_argument("--out", type=Path, default=Path("compare"), metavar="DIR",
                        help="folder for compare.md, compare.png and compare.json (default: ./compare)")
    parser.add_argument("--json", action="store_true", help="print every run's summary as one JSON line, last")
    parser.set_defaults(func=_compare)


def _compare(args: argparse.Namespace) -> int:
    from watchdemo.policies.compare import (
        compare_figure,
        compare_runs,
        markdown,
        text_table,
    )
    from watchdemo.policies.rollouts import make_folder
    from watchdemo.policies.runs import read_run

    goals, label = chosen_goals(args)
    for run in args.runs:
        read_run(run)  # a folder that is no run fails here, before any evaluation
    summaries = compare_runs(args.runs, goals, label, perturb=args.perturb, seed=args.seed, demos=args.demos)
    print(text_table(summaries))
    folder = make_folder(args.out, "--out")
    atomic_write_text(folder / "compare.md", markdown(summaries))
    atomic_write_json(folder / "compare.json", summaries, indent=1)
    written = [folder / "compare.md", compare_figure(summaries, folder / "compare.png"), folder / "compare.json"]
    print(f"wrote {', '.join(str(path) for path in written)}")
    if args.json:
        print(json.dumps(summaries))
    return 0


def _register_convert(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "convert",
        help="rewrite a run from an older watchdemo (policy.zip, vecnormalize.pkl) as tensors and JSON, "
        "without running anything the files hold",
        description=(
            "Read the pickle files an older watchdemo saved in a run folder and its checkpoint (policy.zip, "
            "vecnormalize.pkl) and write the tensors and JSON that eval and train --resume load now "
            "(policy.pt, policy.json, optimizer.pt, normalizer.json) next to them. The weights are read as "
            "tensors only, the network is built from the run's config.json, and the statistics are read by an "
            "unpickler that makes numpy arrays and nothing else, so a crafted file runs no code."
        ),
    )
    parser.add_argument("run", type=Path, metavar="RUN", help="a run folder from an older 'watchdemo train'")
    parser.set_defaults(func=_convert)


def _convert(args: argparse.Namespace) -> int:
    from watchdemo.policies import runs
    from watchdemo.policies.convert import convert_run

    for folder in convert_run(args.run):
        written = [runs.POLICY, runs.POLICY_SPEC, runs.OPTIMIZER]
        written += [runs.NORMALIZER] if (folder / runs.NORMALIZER).is_file() else []
        print(f"converted {folder}: wrote {', '.join(written)}")
    print(f"eval and train --resume read the new files; {runs.PICKLED_POLICY} and {runs.PICKLED_NORMALIZER} "
          "can be deleted")
    return 0
