"""The report's picture of cycle-consistency (paper, section 4.5): the hidden states an agent
compares, those of succeeding and of failing episodes, on their first two principal
components (``arp cycle``'s ``projection``), one panel per method."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from arp_lightning.atomic import save_figure_atomic
from arp_lightning.evaluation.cycle_consistency import PAIR_TYPES
from arp_lightning.experiments.seed_stats import markdown_table, paper_cell, percent
from arp_lightning.experiments.spec import slug

CYCLE_ARROWS = {"succ_succ_across_levels": "(succ, succ) across levels ↑",
                "fail_fail_across_levels": "(fail, fail) across levels ↑",
                "succ_fail_within_level": "(succ, fail) within a level ↓"}
OUTCOME_COLORS = {True: "tab:green", False: "tab:red"}


def cycle_figure(projections: dict[str, tuple[int, list[dict[str, Any]]]]):
    """One panel per method (``projections[method] = (seed, projection)``): each compared
    trajectory as a line of its last steps, ending in a dot, green where the episode
    succeeded and red where it failed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(projections), figsize=(3.6 * len(projections), 3.4),
                             dpi=100, squeeze=False)
    for ax, (method, (seed, trajectories)) in zip(axes[0], projections.items(), strict=True):
        for outcome in (True, False):
            shown = [t for t in trajectories if t["success"] is outcome]
            for i, trajectory in enumerate(shown):
                xs, ys = zip(*trajectory["points"], strict=True)
                color = OUTCOME_COLORS[outcome]
                ax.plot(xs, ys, "-", color=color, alpha=0.5, linewidth=1,
                        label=("success" if outcome else "failure") if i == 0 else None)
                ax.plot(xs[-1], ys[-1], "o", color=color, markersize=3)
        ax.set_title(f"{method} (seed {seed})", fontsize=9)
        ax.set_xlabel("PC 1", fontsize=8)
        ax.set_ylabel("PC 2", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def cycle_tables(scores: dict[str, dict[str, list[dict]]], tasks: list[str], methods: list[str],
                 paper: dict[str, dict[str, Any]], figures: dict[str, str]) -> str:
    """Table 3's layout per task with cycle-consistency results: a row per pair type, a
    column per method (ours, then the paper's), and the task's figure of hidden states
    (``figures[task]``, a file beside the report) under it."""
    parts = []
    for task in tasks:
        by_method = scores.get(task, {})
        if not any(f"cycle/{PAIR_TYPES[0]}" in r for m in methods for r in by_method.get(m, [])):
            continue  # not measured on this task
        header = ["pair"] + [h for m in methods for h in (m, f"{m} paper")]
        rows = [[CYCLE_ARROWS[pair]] + [cell for m in methods for cell in (
            percent(by_method.get(m, []), f"cycle/{pair}", factor=1.0),
            paper_cell(paper, m, task, pair))] for pair in PAIR_TYPES]
        parts += [f"## Cycle-consistency of hidden states on {task} test levels (%)",
                  markdown_table(header, rows)]
        if task in figures:
            parts.append(f"The compared hidden states (the last steps of each level's first "
                         f"success and first failure) on their first two principal "
                         f"components, one seed per method; green: success, red: failure.\n\n"
                         f"![hidden states on {task}]({figures[task]})")
    return "\n\n".join(parts)


def cycle_figures(runs: dict[str, dict[str, list[Any]]], folder: Path) -> dict[str, str]:
    """Per task with projected hidden states, ``cycle_<task>.png`` in ``folder`` (the first
    recorded seed of each method); returns the file names by task."""
    figures = {}
    for task, by_method in runs.items():
        projections = {}
        for method, seeds in by_method.items():
            drawn = next((r for r in seeds if r.cycle and r.cycle.get("projection")), None)
            if drawn is not None:
                projections[method] = (drawn.seed, drawn.cycle["projection"])
        if projections:
            figures[task] = f"cycle_{slug(task)}.png"
            save_figure_atomic(cycle_figure(projections), folder / figures[task])
    return figures
