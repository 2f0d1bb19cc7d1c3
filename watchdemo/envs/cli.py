"""``watchdemo env``: look at the shelf-placement scene and measure the scripted baselines."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from watchdemo.core.errors import UserError
from watchdemo.core.files import atomic_path

#: Largest image the model's offscreen buffer holds.
MAX_WIDTH, MAX_HEIGHT = 960, 720


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``env show`` and ``env baselines`` to ``subparsers``."""
    env_parser = subparsers.add_parser(
        "env",
        help="the simulated shelf-placement workspace",
        description="The MuJoCo shelf-placement env (watchdemo/ShelfPlace-v0): render it, run its baselines.",
    )
    commands = env_parser.add_subparsers(dest="env_command", metavar="ENV_COMMAND", required=True)

    show = commands.add_parser(
        "show",
        help="render the scene to a PNG",
        description=(
            "Render the scene with the cube held at the start and the goal marked (a green box). "
            "With --run, first run a scripted controller to the goal and draw the tool's path."
        ),
    )
    show.add_argument("--goal", default="0.47,0,0.42", help="goal X,Y,Z in metres, env world frame (default: %(default)s)")
    show.add_argument("--out", default="scene.png", type=Path, help="PNG file to write (default: %(default)s)")
    show.add_argument(
        "--run",
        choices=("none", "straight", "viapoint"),
        default="none",
        help="scripted controller to run before rendering (default: %(default)s)",
    )
    show.add_argument("--camera", choices=("scene", "left"), default="scene", help="camera (default: %(default)s)")
    show.add_argument("--width", type=int, default=960, help=f"image width, at most {MAX_WIDTH} (default: %(default)s)")
    show.add_argument("--height", type=int, default=720, help=f"image height, at most {MAX_HEIGHT} (default: %(default)s)")
    show.set_defaults(func=_show)

    baselines = commands.add_parser(
        "baselines",
        help="success rates of the straight-line and via-point controllers",
        description=(
            "Run the straight-line controller and the lift-and-reach via-point controller once per goal "
            "of a goal set and report success rate, collision rate and median placement error. "
            "The last line printed is JSON with --json."
        ),
    )
    baselines.add_argument(
        "--goals", default="uniform:100", help="goal set: demo, between or uniform:N (default: %(default)s)"
    )
    baselines.add_argument("--seed", type=int, default=0, help="seed of the goal draw and resets (default: %(default)s)")
    baselines.add_argument("--json", action="store_true", help="print the results as one JSON line")
    baselines.set_defaults(func=_baselines)


def _show(args: argparse.Namespace) -> int:
    from watchdemo.envs.goals import parse_goal

    goal = parse_goal(args.goal)
    if not (0 < args.width <= MAX_WIDTH and 0 < args.height <= MAX_HEIGHT):
        raise UserError(f"image size {args.width}x{args.height}: width must be 1-{MAX_WIDTH}, height 1-{MAX_HEIGHT}")
    if not args.out.parent.is_dir():
        raise UserError(f"cannot write {args.out}: folder {args.out.parent} does not exist")

    import gymnasium as gym
    import matplotlib.pyplot as plt

    import watchdemo.envs  # noqa: F401  (registers the env)
    from watchdemo.envs.controllers import CONTROLLERS, run_controller
    from watchdemo.envs.rendering import render_frame

    env = gym.make("watchdemo/ShelfPlace-v0", goals="demo")
    path = None
    if args.run == "none":
        env.reset(seed=0, options={"goal": goal})
    else:
        trajectory = run_controller(env, CONTROLLERS[args.run](env), goal, seed=0)
        path = trajectory.tool_path
        outcome = trajectory.infos[-1]
        print(
            f"{args.run}: success={outcome['is_success']} collision={outcome['collision']} "
            f"placement_error={outcome['placement_error'] * 100:.1f} cm"
        )
    image = render_frame(env, path=path, camera=args.camera, width=args.width, height=args.height)
    env.close()
    with atomic_path(args.out) as partial:
        plt.imsave(partial, image)
    print(f"wrote {args.out}")
    return 0


def _baselines(args: argparse.Namespace) -> int:
    from watchdemo.envs.baselines import evaluate_baselines
    from watchdemo.envs.goals import goal_set

    goal_set(args.goals, seed=args.seed)  # a bad spec fails here, before anything heavy loads
    results = evaluate_baselines(args.goals, seed=args.seed)
    if args.json:
        print(json.dumps(results))
        return 0
    print(f"{'controller':<10} {'success':>8} {'collision':>10} {'median error':>13}")
    for name, stats in results.items():
        print(
            f"{name:<10} {stats['success_rate']:>8.0%} {stats['collision_rate']:>10.0%} "
            f"{stats['median_placement_error'] * 100:>10.1f} cm"
        )
    return 0
