"""The paper's orderings of methods (``ARP-DT+ >= ARP-DT > InstructRL``), checked on an
experiment's results: each step's means over seeds, whether it holds, and whether the seeds'
spread makes it a tie."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from arp_lightning.experiments.seed_stats import fmt, mean, values

RELATIONS = {">=": np.greater_equal, ">": np.greater, "<=": np.less_equal, "<": np.less}

DEFAULT_METRIC = "test/expert_normalized_score"


def parse_order(order: str) -> tuple[list[str], list[str]]:
    """``"ARP-DT+ >= ARP-DT > InstructRL"`` -> (methods, relations)."""
    parts = re.split(r"\s+(>=|<=|>|<)\s+", order.strip())
    return parts[0::2], parts[1::2]


def check_ordering(scores: dict[str, dict[str, list[dict]]], ordering: dict[str, Any],
                   task: str) -> tuple[str, str]:
    """(verdict, the numbers): "holds" / "does not hold" / "n/a" for one task."""
    names, relations = parse_order(ordering["order"])
    metric = ordering.get("metric", DEFAULT_METRIC)
    means = [mean(scores.get(task, {}).get(name, []), metric) for name in names]
    numbers = " ".join(
        [f"{names[0]} {fmt(means[0])}"]
        + [f"{rel} {name} {fmt(m)}" for rel, name, m in zip(relations, names[1:], means[1:],
                                                               strict=True)])
    if any(m is None for m in means):
        return "n/a (not measured)", numbers
    holds = all(step.holds for step in _steps(scores, ordering, task))
    return ("holds" if holds else "does not hold"), numbers


@dataclass(frozen=True)
class Step:
    """One step ``a rel b`` of an ordering: its two means over seeds and the larger of their
    seed stds (None where a side has a single seed: no spread to compare with)."""

    a: str
    rel: str
    b: str
    mean_a: float
    mean_b: float
    spread: float | None

    @property
    def within_spread(self) -> bool:
        return self.spread is not None and abs(self.mean_a - self.mean_b) < self.spread

    @property
    def holds(self) -> bool:
        # scores are fractions of episodes: compare the means, not their float32 rounding
        return bool(RELATIONS[self.rel](round(self.mean_a, 6), round(self.mean_b, 6)))


def _steps(scores: dict[str, dict[str, list[dict]]], ordering: dict[str, Any],
           task: str) -> list[Step]:
    """The measured steps of an ordering (where both sides are measured)."""
    names, relations = parse_order(ordering["order"])
    metric = ordering.get("metric", DEFAULT_METRIC)
    measured = [values(scores.get(task, {}).get(name, []), metric) for name in names]
    out = []
    for i, rel in enumerate(relations):
        x, y = measured[i : i + 2]
        if x and y:
            spread = max(np.std(x), np.std(y)) if len(x) >= 2 and len(y) >= 2 else None
            out.append(Step(names[i], rel, names[i + 1], float(np.mean(x)), float(np.mean(y)),
                            None if spread is None else float(spread)))
    return out


def gaps_within_spread(scores: dict[str, dict[str, list[dict]]], ordering: dict[str, Any],
                       task: str) -> list[str]:
    """The ordering's steps whose two means lie closer than the larger of their seed stds
    (``ARP-DT 0.267 > InstructRL 0.257, gap 0.010 against std 0.029``): at these seeds such
    a step, holding or not, is a tie."""
    return [f"{s.a} {fmt(s.mean_a)} {s.rel} {s.b} {fmt(s.mean_b)}, gap "
            f"{fmt(abs(s.mean_a - s.mean_b))} against std {fmt(s.spread)}"
            for s in _steps(scores, ordering, task) if s.within_spread]


def ordering_verdict(scores: dict[str, dict[str, list[dict]]], ordering: dict[str, Any],
                     task: str) -> str:
    """"holds", "does not hold" (a step fails by more than the seeds' spread), "a tie at
    these seeds" (no step fails by more, and one step, holding or not, lies within it; with
    whether the means hold) or "n/a (not measured)"."""
    means, _ = check_ordering(scores, ordering, task)
    if means.startswith("n/a"):
        return means
    steps = _steps(scores, ordering, task)
    if any(not s.holds and not s.within_spread for s in steps):
        return "does not hold"
    if any(s.within_spread for s in steps):
        return f"a tie at these seeds (the means {'hold' if means == 'holds' else 'do not'})"
    return "holds"
