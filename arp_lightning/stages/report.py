"""``arp report``: a results table (Markdown + CSV) and score plots from evaluation runs."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from arp_lightning.atomic import save_figure_atomic, write_text_atomic
from arp_lightning.registry import stage

COLUMNS = (
    ("train", "expert_normalized_score"), ("test", "expert_normalized_score"),
    ("train", "success_rate"), ("test", "success_rate"), ("test", "goal_misgeneralization"),
    ("test", "episode_length"),
)


def rate_text(value: float | None) -> str:
    """A rate with three decimals, or "n/a" for NaN / None (nothing to measure)."""
    return "n/a" if value is None or math.isnan(value) else f"{value:.3f}"


def json_ready(value: Any) -> Any:
    """``value`` with every NaN (nothing to measure) as None, JSON's null, in nested dicts
    and lists too."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_ready(v) for v in value]
    return None if isinstance(value, float) and math.isnan(value) else value


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A ``results.csv``: a field with a comma (``ARP-DT (oracle, R scale 0.1)``) is quoted,
    so every row keeps the header's columns."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue()


def _mean_std(values: list[float]) -> str:
    values = [v for v in values if v is not None and not math.isnan(v)]
    if not values:
        return "n/a"
    if len(values) == 1:
        return f"{values[0]:.3f}"
    return f"{np.mean(values):.3f} ± {np.std(values):.3f}"


def results_table(evaluations: dict[str, list[dict[str, Any]]]) -> str:
    """Markdown table, one row per method: mean ± std over its seeds."""
    header = ["method", "seeds", *(f"{env} {metric.replace('_', ' ')}" for env, metric in COLUMNS)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, runs in evaluations.items():
        seeds = ", ".join(str(r.get("seed", "?")) for r in runs)
        cells = [_mean_std([r.get(f"{env}/{metric}") for r in runs]) for env, metric in COLUMNS]
        lines.append("| " + " | ".join([method, seeds, *cells]) + " |")
    return "\n".join(lines)


def draw_scores(ax, evaluations: dict[str, list[dict[str, Any]]]) -> None:
    """Bars of the expert-normalized score on train and test levels per method, with the
    standard deviation over seeds as error bars."""
    methods = list(evaluations)
    x = np.arange(len(methods))
    for i, env in enumerate(("train", "test")):
        values = [[r.get(f"{env}/expert_normalized_score") or 0.0 for r in evaluations[m]]
                  for m in methods]
        ax.bar(x + (i - 0.5) * 0.38, [np.mean(v) for v in values], 0.38,
               yerr=[np.std(v) for v in values], label=f"{env} levels", capsize=3)
    ax.set_xticks(x, methods, fontsize=8, rotation=20 if len(methods) > 3 else 0)
    ax.set_ylabel("expert-normalized score")
    ax.set_ylim(0, 1.1)
    ax.legend(fontsize=8)


def scores_figure(evaluations: dict[str, list[dict[str, Any]]]):
    """:func:`draw_scores` as a figure of its own."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=100)
    draw_scores(ax, evaluations)
    fig.tight_layout()
    return fig


@stage("report")
def report(evaluations: dict[str, list[str]], out: str = "runs/report.md") -> None:
    """Results table (Markdown + CSV) and plots from ``arp evaluate`` results.

    Args:
        evaluations: method name -> its ``evaluation.json`` files (one per seed).
        out: the Markdown report; ``scores.png`` and ``results.csv`` go beside it.
    """
    loaded = {}
    for method, files in evaluations.items():
        if not files:
            raise ValueError(f"evaluations.{method}: give at least one evaluation.json")
        for f in files:
            if not Path(f).is_file():
                raise FileNotFoundError(f"evaluations.{method}: {f} not found (run arp evaluate)")
        loaded[method] = [json.loads(Path(f).read_text()) for f in files]
    out_path = Path(out)
    folder = out_path.parent
    folder.mkdir(parents=True, exist_ok=True)
    table = results_table(loaded)
    save_figure_atomic(scores_figure(loaded), folder / "scores.png")
    keys = [f"{e}/{m}" for e, m in COLUMNS]
    write_text_atomic(folder / "results.csv", csv_text(
        ["method", "seed", *keys],
        ([method, str(r.get("seed")), *(str(r.get(k)) for k in keys)]
         for method, runs in loaded.items() for r in runs)))
    curves = []
    for method, files in evaluations.items():
        for f, r in zip(files, loaded[method], strict=True):
            for env in ("train", "test"):
                png = Path(f).parent / f"reward_curves_{env}.png"
                if png.is_file():
                    rel = os.path.relpath(png, folder)
                    curves.append(f"![{method} seed {r.get('seed')} {env}]({rel})")
    episodes = sorted({r.get("episodes") for runs in loaded.values() for r in runs})
    text = "\n\n".join([
        "# Results",
        f"Expert-normalized score = agent success / expert success on the same levels; "
        f"goal misgeneralization = the fraction of episodes that reached the training goal's "
        f"place without success (n/a where the env declares none); "
        f"{', '.join(map(str, episodes))} episodes per env and seed (mean ± std over seeds).",
        table,
        "![expert-normalized scores](scores.png)",
        "## Online reward and return along rollouts",
        "\n".join(curves) or "(no recorded rollouts)",
    ]) + "\n"
    write_text_atomic(out_path, text)
    print(table)
    print(f"arp report: wrote {out_path}")
