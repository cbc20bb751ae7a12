"""Numbers over seeds as an experiment's report writes them: a metric's values and mean over
the seeds' results, mean ± std in %, a rate with three decimals, the paper's number for a
cell, a Markdown table."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def values(runs: Sequence[dict[str, Any]], key: str) -> list[float]:
    """The seeds' values of ``key`` (those measured: not None, not NaN)."""
    return [float(r[key]) for r in runs if r.get(key) is not None and not math.isnan(r[key])]


def mean(runs: Sequence[dict[str, Any]], key: str) -> float | None:
    """The mean over seeds of ``key`` (None: nothing measured)."""
    measured = values(runs, key)
    return float(np.mean(measured)) if measured else None


def percent(runs: Sequence[dict[str, Any]], key: str, factor: float = 100.0,
            digits: int = 1) -> str:
    """Mean ± std over seeds in % (``factor`` 1: as measured), e.g. ``63.3 ± 2.0`` ("n/a":
    nothing measured)."""
    scaled = [v * factor for v in values(runs, key)]
    if not scaled:
        return "n/a"
    if len(scaled) == 1:
        return f"{scaled[0]:.{digits}f}"
    return f"{np.mean(scaled):.{digits}f} ± {np.std(scaled):.{digits}f}"


def fmt(value: float | None) -> str:
    """A rate with three decimals ("n/a": None)."""
    return "n/a" if value is None else f"{value:.3f}"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of ``header`` and ``rows``."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def paper_cell(paper: dict[str, dict[str, Any]], method: str, task: str, key: str) -> str:
    """The paper's number for a cell, with where it is printed: ``72.36 ± 3.48 (Table 6)``."""
    entry = paper.get(method, {}).get(task, {})
    if key not in entry:
        return "–"
    return f"{entry[key]} ({entry['source']})" if entry.get("source") else str(entry[key])
