"""Cycle-consistency of the policy's hidden states (paper, section 4.5 and appendix D).

For trajectories tau1, tau2 of hidden states h and a step i of tau1, j is i's nearest
neighbour in tau2 and k is j's nearest neighbour in tau1; i is cycle-consistent if
|i - k| <= 1. Each trajectory contributes its last ``last_steps`` steps. Those steps on the
first two principal components of them all are the picture the paper draws of succeeding
and failing episodes (section 4.5).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch


def cycle_consistent_steps(h1: torch.Tensor, h2: torch.Tensor, tolerance: int = 1) -> torch.Tensor:
    """[N1] bool: which steps i of ``h1`` [N1, W] return to within ``tolerance`` of
    themselves through their nearest neighbour in ``h2`` [N2, W] (L2 distance)."""
    d = torch.cdist(h1.float(), h2.float())
    j = d.argmin(dim=1)
    k = d.argmin(dim=0)[j]
    return (torch.arange(len(h1), device=h1.device) - k).abs() <= tolerance


def cycle_consistency(h1: torch.Tensor, h2: torch.Tensor, last_steps: int = 10) -> float:
    """The fraction of the last ``last_steps`` steps of tau1 that are cycle-consistent with
    the last ``last_steps`` steps of tau2."""
    return float(cycle_consistent_steps(h1[-last_steps:], h2[-last_steps:]).float().mean())


@dataclass(frozen=True)
class Trajectory:
    """A rollout's hidden states [T, W], its level and whether it reached the goal."""

    hidden: torch.Tensor
    level: int
    success: bool


PAIR_TYPES = ("succ_succ_across_levels", "fail_fail_across_levels", "succ_fail_within_level")


def cycle_consistency_table(
    trajectories: Sequence[Trajectory], last_steps: int = 10
) -> dict[str, float]:
    """Percentages for the paper's three pair types (Table 3); NaN where a type has no pair.

    (succ, succ) and (fail, fail) pair trajectories from different levels (higher is
    better); (succ, fail) pairs a success with a failure on the same level (lower is
    better). Each unordered pair counts in both directions.
    """
    succ = [t for t in trajectories if t.success]
    fail = [t for t in trajectories if not t.success]
    pairs = {
        PAIR_TYPES[0]: [(a, b) for a, b in itertools.permutations(succ, 2) if a.level != b.level],
        PAIR_TYPES[1]: [(a, b) for a, b in itertools.permutations(fail, 2) if a.level != b.level],
        PAIR_TYPES[2]: [
            pair for a, b in itertools.product(succ, fail) if a.level == b.level
            for pair in ((a, b), (b, a))
        ],
    }
    return {
        name: 100.0 * float(np.mean([cycle_consistency(a.hidden, b.hidden, last_steps)
                                     for a, b in ps])) if ps else float("nan")
        for name, ps in pairs.items()
    }


def hidden_state_projection(trajectories: Sequence[Trajectory],
                            last_steps: int = 10) -> list[dict]:
    """The last ``last_steps`` hidden states of each trajectory on the first two principal
    components of all of them: ``[{level, success, points: [[x, y], ...]}, ...]``. Each
    component's sign is fixed (its largest loading positive), so a rerun draws the same
    picture; a width of one gives y = 0."""
    if not trajectories:
        return []
    tails = [t.hidden[-last_steps:].double() for t in trajectories]
    states = torch.cat(tails)
    centred = states - states.mean(dim=0)
    _, _, components = torch.linalg.svd(centred, full_matrices=False)
    components = components[:2]
    largest = components.gather(1, components.abs().argmax(dim=1, keepdim=True))
    points = centred @ (components * largest.sign()).T
    if points.shape[1] == 1:
        points = torch.cat([points, torch.zeros_like(points)], dim=1)
    out, start = [], 0
    for trajectory, tail in zip(trajectories, tails, strict=True):
        out.append({"level": int(trajectory.level), "success": bool(trajectory.success),
                    "points": points[start : start + len(tail)].round(decimals=4).tolist()})
        start += len(tail)
    return out
