"""The target-return sweeps of an experiment's evaluations, gathered for its report: per task
the (method, env) pairs that were swept, each seed's success and R_0 per quantile, and the
figure of mean success against the quantile (the Decision Transformer's target-return plot;
paper, section 3.2). :mod:`.report` writes them as a table beside the figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


def success_key(quantile: float) -> str:
    """Where :func:`seed_numbers` keeps a seed's success at ``quantile``."""
    return f"success {quantile:g}"


def start_key(quantile: float) -> str:
    """Where :func:`seed_numbers` keeps a seed's R_0 at ``quantile``."""
    return f"R_0 {quantile:g}"


@dataclass(frozen=True)
class Swept:
    """One method's sweeps on one env of a task: the quantiles any seed played and per seed
    its numbers by :func:`success_key`, :func:`start_key` and ``span`` (max - min success)."""

    method: str
    env: str
    quantiles: tuple[float, ...]
    seeds: list[dict[str, float]]

    def mean_success(self, quantile: float) -> float | None:
        values = [s[success_key(quantile)] for s in self.seeds
                  if s.get(success_key(quantile)) is not None]
        return float(np.mean(values)) if values else None


def seed_numbers(record: dict[str, Any]) -> dict[str, float]:
    """One seed's sweep of one env (the evaluation JSON's ``return_sweep.<env>``) as flat
    numbers: success and R_0 per quantile, and the span."""
    numbers = {"span": record["success_span"]}
    for point in record["points"]:
        numbers[success_key(point["quantile"])] = point["success_rate"]
        numbers[start_key(point["quantile"])] = point["initial_return"]
    return numbers


def swept(runs_by_method: dict[str, Sequence[dict[str, Any]]],
          methods: Sequence[str]) -> list[Swept]:
    """The (method, env) pairs of one task whose evaluations hold a sweep, in ``methods``'
    order, the envs in the order the evaluations name them."""
    found = []
    for method in methods:
        runs = [r["return_sweep"] for r in runs_by_method.get(method, [])
                if r.get("return_sweep")]
        for env in dict.fromkeys(env for sweep in runs for env in sweep):
            records = [sweep[env] for sweep in runs if env in sweep]
            quantiles = sorted({p["quantile"] for record in records for p in record["points"]})
            found.append(Swept(method, env, tuple(quantiles), list(map(seed_numbers, records))))
    return found


def return_sweep_figure(by_task: dict[str, list[Swept]]):
    """One panel per task: mean success over seeds against the target return's quantile, a
    line per method (test envs solid, train envs dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(by_task), figsize=(4.5 * len(by_task), 3.5), dpi=100,
                             squeeze=False)
    for ax, (task, sweeps) in zip(axes[0], by_task.items(), strict=True):
        colors = {m: f"C{i}" for i, m in enumerate(dict.fromkeys(s.method for s in sweeps))}
        for s in sweeps:
            ax.plot(s.quantiles, [s.mean_success(q) for q in s.quantiles],
                    "o-" if s.env == "test" else "o--", color=colors[s.method],
                    label=f"{s.method} {s.env}")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("target return R_0: quantile of the training returns", fontsize=8)
        ax.set_ylabel("success (mean over seeds)")
        ax.set_title(task, fontsize=10)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
