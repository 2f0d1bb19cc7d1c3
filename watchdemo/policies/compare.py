"""One table for many runs: each evaluated on the same goals and setting, side by side, as text, Markdown and a plot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.files import atomic_path

#: The columns of the table: (summary key, heading, format), a percentage where the format is "%".
COLUMNS = (
    ("success_rate", "success", "%"),
    ("placement_error_cm_median", "median error (cm)", ".2f"),
    ("collision_rate", "collisions", "%"),
    ("dtw_demos", "DTW to demos (cm)", ".1f"),
    ("dtw_virtual", "DTW to virtual person (cm)", ".1f"),
    ("path_length_m_mean", "path (m)", ".2f"),
    ("jerk_mean", "jerk (m/s^3)", ".1f"),
)


def run_names(runs: list[Path]) -> list[str]:
    """Short names of run folders: their own names, or their whole paths where two share a name."""
    names = [Path(run).name for run in runs]
    return [name if names.count(name) == 1 else str(run) for name, run in zip(names, runs)]


def compare_runs(
    runs: list[Path], goals: np.ndarray, label: str, perturb: bool = False, seed: int = 0, demos: str | None = None
) -> list[dict[str, Any]]:
    """Evaluate every run on ``goals`` in one setting; return their summaries, each with its ``name``.

    ``demos`` (a demos folder or built-in set) is what every run's ``dtw_demos`` is measured against,
    loaded once; without it, each run's own demos.
    """
    from watchdemo.policies.demos import load_demonstrations
    from watchdemo.policies.evaluate import evaluate

    reference = load_demonstrations(demos) if demos else None
    return [
        {"name": name, **evaluate(run, goals, perturb=perturb, seed=seed, demos=reference, label=label).summary()}
        for name, run in zip(run_names(runs), runs)
    ]


def _cell(value: float | None, form: str) -> str:
    if value is None:
        return "-"
    return f"{value:.0%}" if form == "%" else format(value, form)


def table_rows(summaries: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The table's headings and one row of cells per run."""
    headings = ["run", "algo", *(heading for _, heading, _ in COLUMNS)]
    rows = [[s["name"], s["algo"], *(_cell(s[key], form) for key, _, form in COLUMNS)] for s in summaries]
    return headings, rows


def text_table(summaries: list[dict[str, Any]]) -> str:
    """The table in aligned plain text, for the terminal."""
    headings, rows = table_rows(summaries)
    widths = [max(len(cell) for cell in column) for column in zip(headings, *rows)]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(line, widths)).rstrip() for line in (headings, *rows)]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def markdown(summaries: list[dict[str, Any]]) -> str:
    """The table as a Markdown document, with the goals and setting it was measured on."""
    headings, rows = table_rows(summaries)
    first = summaries[0]
    references = sorted({str(s["demos"]) for s in summaries})
    lines = [
        "# Runs compared",
        "",
        f"Goals: {first['goals']} ({first['n_goals']}), {'perturbed' if first['perturb'] else 'clean'}. "
        f"DTW to demos: to the nearest of {', '.join(references)} moved onto each episode's start and goal; "
        "DTW to the virtual person only where it made the demos.",
        "",
        "| " + " | ".join(headings) + " |",
        "|" + "---|" * len(headings),
        *("| " + " | ".join(row) + " |" for row in rows),
    ]
    return "\n".join(lines) + "\n"


def compare_figure(summaries: list[dict[str, Any]], out: Path) -> Path:
    """Save one bar chart per figure of the table, a bar per run, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s["name"] for s in summaries]
    figure, axes = plt.subplots(1, len(COLUMNS), figsize=(2.3 * len(COLUMNS), 3.6))
    colours = plt.colormaps["tab10"](np.arange(len(names)) % 10)
    for ax, (key, heading, form) in zip(axes, COLUMNS):
        values = [np.nan if s[key] is None else s[key] * (100 if form == "%" else 1) for s in summaries]
        ax.bar(range(len(names)), values, color=colours)
        ax.set_title(f"{heading} (%)" if form == "%" else heading, fontsize=9)
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    first = summaries[0]
    figure.suptitle(f"{first['goals']} ({first['n_goals']} goals){', perturbed' if first['perturb'] else ''}")
    figure.tight_layout()
    with atomic_path(out) as partial:
        figure.savefig(partial, dpi=110)
    plt.close(figure)
    return Path(out)
