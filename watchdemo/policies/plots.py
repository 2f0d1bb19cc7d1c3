"""Figures of an evaluation: the paper's paths figure, and the placement error of every goal.

* :func:`paths_figure`: as the paper's Fig. (learning task, right): the demonstrations in red,
  the policy's paths in green, the goals, and the shelf drawn in; a 3-D view and a side view.
* :func:`errors_figure`: placement error per goal, green where placed, red where not, the 2 cm
  success line, and where on the shelf each goal lies (coloured by its error).
* :func:`regions_figure`: a heat map of the success rate over each board's goal region
  (:mod:`watchdemo.policies.generalisation`), with the demos' goals and the goals outside their hull.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from watchdemo.core.files import atomic_path
from watchdemo.envs import goals as shelf
from watchdemo.policies.evaluate import Evaluation

DEMO_COLOUR = "tab:red"
POLICY_COLOUR = "tab:green"
SHELF_COLOUR = "0.6"


def _shelf_slabs() -> list[tuple[float, float]]:
    """(bottom, top) heights of the shelf's horizontal parts: plinth, boards, top panel."""
    slabs = [(0.0, shelf.BOARD_TOPS[0])]
    slabs += [(top - shelf.PANEL_THICKNESS, top) for top in shelf.BOARD_TOPS[1:]]
    slabs.append((shelf.TOP_UNDERSIDE_Z, shelf.TOP_UNDERSIDE_Z + shelf.PANEL_THICKNESS))
    return slabs


def _draw_shelf_3d(ax) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    x0, x1, w = shelf.SHELF_FRONT_X, shelf.SHELF_BACK_X, shelf.SHELF_HALF_WIDTH
    faces = []
    for _, top in _shelf_slabs():
        faces.append([(x0, -w, top), (x1, -w, top), (x1, w, top), (x0, w, top)])
    height = shelf.TOP_UNDERSIDE_Z + shelf.PANEL_THICKNESS
    for y in (-w, w):
        faces.append([(x0, y, 0), (x1, y, 0), (x1, y, height), (x0, y, height)])
    ax.add_collection3d(Poly3DCollection(faces, facecolor=SHELF_COLOUR, edgecolor="0.3", alpha=0.25))


def _draw_shelf_side(ax) -> None:
    from matplotlib.patches import Rectangle

    for bottom, top in _shelf_slabs():
        ax.add_patch(
            Rectangle((shelf.SHELF_FRONT_X, bottom), shelf.SHELF_BACK_X - shelf.SHELF_FRONT_X, top - bottom, color=SHELF_COLOUR)
        )


def paths_figure(evaluation: Evaluation, demo_paths: list[np.ndarray], out: Path, max_paths: int = 12) -> Path:
    """Save the demos (red) and up to ``max_paths`` of the policy's paths (green) with the shelf, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=(11, 4.8))
    ax3d = figure.add_subplot(1, 2, 1, projection="3d")
    side = figure.add_subplot(1, 2, 2)
    _draw_shelf_3d(ax3d)
    _draw_shelf_side(side)
    shown = evaluation.results[:max_paths]
    for paths, colour, label in (
        (demo_paths, DEMO_COLOUR, "demonstrations"),
        ([r.tool_path for r in shown], POLICY_COLOUR, "policy"),
    ):
        for number, path in enumerate(paths):
            ax3d.plot(*path.T, color=colour, lw=1.5, label=label if number == 0 else None)
            side.plot(path[:, 0], path[:, 2], color=colour, lw=1.5, label=label if number == 0 else None)
    goals = np.array([r.goal for r in shown])
    ax3d.scatter(*goals.T, color=POLICY_COLOUR, marker="s", s=20)
    side.scatter(goals[:, 0], goals[:, 2], color=POLICY_COLOUR, marker="s", s=20, label="goals")
    ax3d.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", xlim=(0.1, 0.7), ylim=(-0.3, 0.3), zlim=(0, 0.65))
    ax3d.view_init(elev=20, azim=-130)
    side.set(xlabel="x, towards the shelf (m)", ylabel="z, height (m)", xlim=(0.15, 0.7), ylim=(0, 0.7), aspect="equal")
    side.set_title("side view")
    side.legend(loc="upper left", fontsize=8)
    figure.suptitle(f"{evaluation.algo} on {evaluation.goals}{' (perturbed)' if evaluation.perturb else ''}")
    figure.tight_layout()
    with atomic_path(out) as partial:
        figure.savefig(partial, dpi=120)
    plt.close(figure)
    return out


def errors_figure(evaluation: Evaluation, out: Path) -> Path:
    """Save the placement error of every goal (bars) and a map of the goals on the shelf, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    errors = np.array([r.placement_error for r in evaluation.results]) * 100
    success = np.array([r.success for r in evaluation.results])
    goals = np.array([r.goal for r in evaluation.results])
    figure, (bars, shelf_map) = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw={"width_ratios": [3, 2]})
    bars.bar(np.arange(len(errors)), errors, color=np.where(success, POLICY_COLOUR, DEMO_COLOUR))
    bars.axhline(100 * 0.02, color="k", ls="--", lw=1, label="2 cm success radius")
    bars.set(xlabel="goal", ylabel="placement error (cm)", yscale="log")
    bars.set_title(f"{evaluation.algo}: {success.mean():.0%} placed, median {np.median(errors):.2f} cm")
    bars.legend(fontsize=8)
    points = shelf_map.scatter(
        goals[:, 1], goals[:, 2], c=np.minimum(errors, 10), cmap="viridis_r", vmin=0, vmax=10,
        edgecolors=np.where(success, "none", DEMO_COLOUR), linewidths=1.5,
    )
    figure.colorbar(points, ax=shelf_map, label="placement error (cm, capped at 10)")
    shelf_map.set(xlabel="y, across the shelf (m)", ylabel="z, goal height (m)")
    shelf_map.set_title("goals on the shelf (red ring: not placed)")
    figure.tight_layout()
    with atomic_path(out) as partial:
        figure.savefig(partial, dpi=120)
    plt.close(figure)
    return out


def regions_figure(evaluation: Evaluation, out: Path) -> Path:
    """Save the success rate by region of each board as PNG: a heat map seen from above, the robot below it.

    Cells hold their goal count; the demos' goals are black squares, and goals outside the demos'
    hull are ringed, so interpolation and extrapolation can be told apart at a glance.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from watchdemo.policies.generalisation import (
        outside_hull,
        region_edges,
        success_grid,
    )

    goals = np.array([r.goal for r in evaluation.results])
    success = np.array([r.success for r in evaluation.results])
    counts, rates = success_grid(goals, success)
    x_edges, y_edges = region_edges()
    demo_goals = np.zeros((0, 3)) if evaluation.reference is None else evaluation.reference.goals
    outside = outside_hull(goals, demo_goals) if len(demo_goals) else np.ones(len(goals), dtype=bool)
    boards = len(shelf.BOARD_TOPS)
    figure, axes = plt.subplots(boards, 1, figsize=(8, 2.4 * boards), sharex=True, squeeze=False)
    for board in range(boards):
        ax = axes[boards - 1 - board, 0]  # the upper board on top
        image = ax.pcolormesh(y_edges, x_edges, rates[board], cmap="RdYlGn", vmin=0, vmax=1, shading="flat")
        for i in range(len(x_edges) - 1):
            for j in range(len(y_edges) - 1):
                if counts[board, i, j]:
                    ax.text((y_edges[j] + y_edges[j + 1]) / 2, (x_edges[i] + x_edges[i + 1]) / 2,
                            f"{rates[board, i, j]:.0%}\nof {counts[board, i, j]:.0f}", ha="center", va="center", fontsize=7)
        on_board = np.array([shelf.board_of(g) == board for g in goals], dtype=bool)
        ax.scatter(goals[on_board & outside, 1], goals[on_board & outside, 0], s=14, facecolors="none",
                   edgecolors="k", linewidths=0.6, label="goal outside the demos' hull")
        ax.scatter(goals[on_board & ~outside, 1], goals[on_board & ~outside, 0], s=6, color="k", label="goal inside it")
        demos_here = np.array([shelf.board_of(g) == board for g in demo_goals], dtype=bool)
        ax.scatter(demo_goals[demos_here, 1], demo_goals[demos_here, 0], marker="s", s=40, color="k", label="demo goal")
        ax.set(ylabel="x, depth (m)", title=f"{'lower' if board == 0 else 'upper'} board")
        figure.colorbar(image, ax=ax, label="success rate")
    axes[-1, 0].invert_xaxis()  # as the robot sees it: its left (+y) on the left (the axes are shared)
    axes[-1, 0].set_xlabel("y, across the shelf (m), the robot's left on the left")
    figure.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=7)
    figure.suptitle(f"{evaluation.algo} on {evaluation.goals}{' (perturbed)' if evaluation.perturb else ''}: "
                    "success by region")
    figure.tight_layout(rect=(0, 0.06, 1, 1))
    with atomic_path(out) as partial:
        figure.savefig(partial, dpi=120)
    plt.close(figure)
    return out
