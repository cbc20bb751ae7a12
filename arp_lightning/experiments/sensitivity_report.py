"""The report's return sensitivity (``arp return-sensitivity``, recorded per agent): how far
each return-conditioned agent's action moves under another window's return-to-go, as a table
per task and as the line put beside an ordering that fails."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from arp_lightning.evaluation.return_sensitivity import VARIANTS
from arp_lightning.experiments.seed_stats import fmt, markdown_table, mean, percent, values

SENSITIVITY = "return_sensitivity"


def _distance(runs: Sequence[dict[str, Any]]) -> str | None:
    """The distance the runs' return sensitivity is measured by: ``tv`` (action
    distributions) or ``l2`` (continuous moves); None where it was not measured."""
    return next((d for d in ("tv", "l2") if values(runs, f"{SENSITIVITY}/permuted/{d}")), None)


def sensitivity_tables(scores: dict[str, dict[str, list[dict]]], tasks: list[str],
                       methods: list[str]) -> str:
    """Per task with measurements, a row per return-conditioned method: how far its action
    moves on its validation windows under another window's return-to-go, the returns plus
    one std and, for scale, another window's frames (mean ± std over seeds)."""
    parts = []
    for task in tasks:
        by_method = scores.get(task, {})
        rows = []
        for method in methods:
            runs = by_method.get(method, [])
            if (distance := _distance(runs)) is not None:
                rows.append([method, distance, *(percent(runs, f"{SENSITIVITY}/{v}/{distance}",
                                                         factor=1.0, digits=3)
                                                 for v in VARIANTS)])
        if rows:
            header = ["method", "distance", "another window's R_t", "R_t + 1 std",
                      "another window's frames"]
            parts += [f"### {task}", markdown_table(header, rows)]
    if not parts:
        return ""
    return "\n\n".join([
        "## Return sensitivity: does the action read R_t? (validation windows)",
        "The action at the last step of each validation window (held-out levels of the "
        "training distribution) against the same window's action under another return-to-go; "
        "tv: total variation between the action distributions, l2: distance between moves. "
        "Near 0 under another R_t, the reward measured online cannot reach the action.",
        *parts])


def sensitivity_line(runs_by_method: dict[str, list[dict]], names: Sequence[str]) -> str:
    """``ARP-DT 0.056 (frames 0.310), ...``: the mean distance under another window's R_t
    (and, for scale, frames) of the named methods where measured."""
    cells = []
    for name in names:
        runs = runs_by_method.get(name, [])
        if (distance := _distance(runs)) is not None:
            read, frames = (mean(runs, f"{SENSITIVITY}/{v}/{distance}")
                            for v in ("permuted", "frame"))
            cells.append(f"{name} {distance} {fmt(read)} (frames {fmt(frames)})")
    return ", ".join(cells)
