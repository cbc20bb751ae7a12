"""The target-return sweep: does the policy read the return it is conditioned on?

Deployment starts from a target return R_0, a quantile of the training dataset's returns
(0.9 in the paper), and subtracts the online reward after each step (paper, section 3.2).
The sweep plays the same levels once per quantile with R_0 = that quantile of the label's
returns, and records success, expert-normalized score, goal misgeneralization and length:
the Decision Transformer's plot of what the agent achieves against the target return it was
given. A flat line (a small ``success_span``, max - min success over the sweep) says the
policy ignores R_t.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from arp_lightning.errors import ConfigError
from arp_lightning.evaluation.evaluate import (
    DEFAULT_ROLLOUT,
    Deployment,
    RolloutSettings,
    evaluate_policy,
)
from arp_lightning.returns import target_return
from arp_lightning.store import TrajectoryStore


@dataclass(frozen=True)
class SweepPoint:
    """One env's scores when deployment starts from R_0 = ``initial_return``, the
    ``quantile`` of the training returns (section 3.2)."""

    quantile: float
    initial_return: float
    success_rate: float
    expert_normalized_score: float
    goal_misgeneralization: float
    length: float


def sweep_quantiles(quantiles: Sequence[float], where: str = "return_quantiles") -> list[float]:
    """The quantiles in increasing order, each once (so R_0 increases along the sweep); one
    line naming ``where`` for an empty list or a quantile outside [0, 1]."""
    if not quantiles or not all(0.0 <= q <= 1.0 for q in quantiles):
        raise ConfigError(f"{where}: give quantiles in [0, 1], e.g. [0.1, 0.5, 0.9, 1.0]; got "
                          f"{list(quantiles)}")
    return sorted(set(map(float, quantiles)))


def initial_returns(train_store: str, label: str, quantiles: Sequence[float]
                    ) -> dict[float, float]:
    """quantile -> R_0, that quantile of the label's episode returns (section 3.2)."""
    store = TrajectoryStore(train_store)
    try:
        return {q: target_return(store, label, q) for q in quantiles}
    finally:
        store.close()


def return_sweep(
    policy: Any,
    deployment: Deployment,
    initial: Mapping[float, float],
    envs: Mapping[str, str],
    episodes: int,
    settings: RolloutSettings = DEFAULT_ROLLOUT,
) -> dict[str, list[SweepPoint]]:
    """Per env, one :class:`SweepPoint` per quantile -> R_0 of ``initial``: ``episodes``
    levels played with ``deployment`` started from that R_0, through :func:`evaluate_policy`
    (the same levels, expert and seed as the evaluation's)."""
    sweep: dict[str, list[SweepPoint]] = {name: [] for name in envs}
    for quantile, start in initial.items():
        metrics, _ = evaluate_policy(policy, replace(deployment, initial_return=start), envs,
                                     episodes, settings, record=0)
        for name, points in sweep.items():
            points.append(SweepPoint(
                quantile, start, metrics[f"{name}/success_rate"],
                metrics[f"{name}/expert_normalized_score"],
                metrics[f"{name}/goal_misgeneralization"], metrics[f"{name}/episode_length"]))
    return sweep


def success_span(points: Sequence[SweepPoint]) -> float:
    """max - min success over the sweep: how far the target return moves the agent."""
    success = [p.success_rate for p in points]
    return max(success) - min(success)


def sweep_record(sweep: Mapping[str, Sequence[SweepPoint]]) -> dict[str, dict[str, Any]]:
    """The sweep as the evaluation JSON holds it: ``{env: {success_span, points: [{quantile,
    initial_return, success_rate, expert_normalized_score, goal_misgeneralization, length},
    ...]}}``."""
    return {name: {"success_span": success_span(points), "points": [asdict(p) for p in points]}
            for name, points in sweep.items()}


def span_text(points: Sequence[SweepPoint]) -> str:
    """``success 0.30 -> 0.42 over R_0 0.12 -> 0.95 (span 0.12)``: lowest R_0 to highest."""
    first, last = points[0], points[-1]
    return (f"success {first.success_rate:.2f} -> {last.success_rate:.2f} over R_0 "
            f"{first.initial_return:.2f} -> {last.initial_return:.2f} "
            f"(span {success_span(points):.2f})")


def sweep_figure(sweep: Mapping[str, Sequence[SweepPoint]]):
    """One panel per env: success and goal misgeneralization (where the env declares it)
    against R_0, each tick labelled with its quantile (the DT target-return plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(sweep), figsize=(4.5 * len(sweep), 3.5), dpi=100,
                             squeeze=False)
    for ax, (name, points) in zip(axes[0], sweep.items(), strict=True):
        starts = [p.initial_return for p in points]
        ax.plot(starts, [p.success_rate for p in points], "o-", label="success")
        misgeneralized = np.array([p.goal_misgeneralization for p in points], float)
        if not np.isnan(misgeneralized).all():
            ax.plot(starts, misgeneralized, "s--", label="goal misgeneralization")
        ax.set_xticks(starts, [f"{p.initial_return:.2f}\nq {p.quantile:g}" for p in points],
                      fontsize=7)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("target return R_0 (quantile of the training returns)", fontsize=8)
        ax.set_ylabel("rate")
        ax.set_title(f"{name} (success span {success_span(points):.2f})", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
