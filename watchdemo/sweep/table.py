"""The results table of a sweep: mean and spread over seeds, as JSON, Markdown and a bar chart.

A row is one task's evaluation in one setting (:func:`watchdemo.sweep.task.run_task`); the table
groups rows by learner, demos, budget and setting, and gives the mean and standard deviation over
seeds of the success rate, the median placement error, the collision rate and the DTW distance to
the virtual human's paths. ``watchdemo sweep`` and ``experiments/learning_task.py`` both write it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from watchdemo.core.files import atomic_path, atomic_write_json, atomic_write_text

#: Figures aggregated over seeds.
FIGURES = ("success_rate", "placement_error_cm_median", "collision_rate", "dtw")
#: What a table line is about: rows that share these differ by seed only.
GROUP = ("variant", "demos", "timesteps", "goals", "perturb")


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and standard deviation over seeds of each figure, one entry per group, in the rows' order."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[key] for key in GROUP), []).append(row)
    table = []
    for key, group in groups.items():
        entry: dict[str, Any] = {**dict(zip(GROUP, key)), "seeds": len(group)}
        for figure in FIGURES:
            values = np.array([row[figure] for row in group], dtype=float)
            entry[figure] = {"mean": float(values.mean()), "std": float(values.std())}
        table.append(entry)
    return table


def markdown(table: list[dict[str, Any]], meta: dict[str, Any], title: str) -> str:
    """The table as Markdown under ``title``, with the command and wall time of ``meta``."""
    lines = [
        f"# {title}",
        "",
        f"Command: `{meta['command']}`. Seeds: {meta['seeds']}. Mean ± std over seeds. "
        f"Tasks: {meta['tasks']} ({meta['skipped']} finished before). Wall time: {meta['seconds'] / 60:.0f} min.",
        "",
        "| variant | demos | steps | goals | perturbed | seeds | success | median error (cm) | collisions | DTW to human (cm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in table:
        cells = [
            e["variant"], e["demos"] or "-", e["timesteps"] or "-", e["goals"], "yes" if e["perturb"] else "no", e["seeds"],
            f"{e['success_rate']['mean']:.0%} ± {e['success_rate']['std']:.0%}",
            f"{e['placement_error_cm_median']['mean']:.2f} ± {e['placement_error_cm_median']['std']:.2f}",
            f"{e['collision_rate']['mean']:.0%} ± {e['collision_rate']['std']:.0%}",
            f"{e['dtw']['mean']:.1f} ± {e['dtw']['std']:.1f}",
        ]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def success_figure(table: list[dict[str, Any]], out: Path) -> Path:
    """Save the success rate (mean, std bars) of each learner in each setting as a PNG bar chart."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    varying = [key for key in ("demos", "timesteps") if len({e[key] for e in table} - {None}) > 1]
    label = {id(e): " ".join(str(e[k]) for k in ("variant", *varying) if e[k] is not None) for e in table}
    learners = list(dict.fromkeys(label.values()))
    settings = list(dict.fromkeys((e["goals"], e["perturb"]) for e in table))
    width = 0.8 / len(settings)
    figure, ax = plt.subplots(figsize=(max(6.0, 0.8 * len(learners) * max(1, len(settings) / 2)), 4.2))
    for k, (goals, perturb) in enumerate(settings):
        entries = [e for e in table if (e["goals"], e["perturb"]) == (goals, perturb)]
        x = [learners.index(label[id(e)]) + (k - (len(settings) - 1) / 2) * width for e in entries]
        ax.bar(x, [100 * e["success_rate"]["mean"] for e in entries], width,
               yerr=[100 * e["success_rate"]["std"] for e in entries], capsize=2,
               label=f"{goals}{' perturbed' if perturb else ''}")
    ax.set_xticks(range(len(learners)), learners, rotation=30, ha="right")
    ax.set(ylabel="success (%, mean ± std over seeds)", ylim=(0, 105))
    ax.legend(fontsize=8)
    figure.tight_layout()
    try:
        with atomic_path(out) as partial:
            figure.savefig(partial, dpi=110, format="png")
    finally:
        plt.close(figure)
    return out


def write_results(stem: Path, rows: list[dict[str, Any]], meta: dict[str, Any], title: str, plot: bool = True) -> list[Path]:
    """Write ``STEM.json`` (meta, table and every row), ``STEM.md`` and (``plot``) ``STEM.png``; return their paths."""
    table = aggregate(rows)
    data, text = Path(f"{stem}.json"), Path(f"{stem}.md")
    atomic_write_json(data, {"meta": meta, "table": table, "runs": rows})
    atomic_write_text(text, markdown(table, meta, title))
    return [data, text] + ([success_figure(table, Path(f"{stem}.png"))] if plot and table else [])
