"""An experiment's report in the paper's layout (section 4): a row per method, a column per
task, train and test expert-normalized scores (mean ± std over seeds, in %), the
goal-misgeneralization rate beside test success, the paper's numbers where it has them,
cycle-consistency (Table 5's layout), success against the target return where it was swept,
reward maps, and each stated ordering checked.

Inputs are results (``arp experiment`` reads them from its ledger): per (task, method) the
evaluation scores (and cycle-consistency table) of every seed, per task and label a reward
map's figures and plots. Writes ``report.md``, ``results.csv`` and ``scores.png`` (and
``return_sweep.png``) into one folder.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from arp_lightning.atomic import save_figure_atomic, write_text_atomic
from arp_lightning.evaluation.cycle_consistency import PAIR_TYPES
from arp_lightning.experiments.sweep_report import (
    Swept,
    return_sweep_figure,
    start_key,
    success_key,
    swept,
)
from arp_lightning.stages.report import COLUMNS, draw_scores, results_table

CYCLE_ARROWS = {"succ_succ_across_levels": "(succ, succ) across levels ↑",
                "fail_fail_across_levels": "(fail, fail) across levels ↑",
                "succ_fail_within_level": "(succ, fail) within a level ↓"}
RELATIONS = {">=": np.greater_equal, ">": np.greater, "<=": np.less_equal, "<": np.less}
DEFAULT_METRIC = "test/expert_normalized_score"
MISGENERALIZATION = "test/goal_misgeneralization"


@dataclass(frozen=True)
class SeedRun:
    """One seed's results for one (task, method): ``arp evaluate``'s scores and ``arp
    cycle``'s table."""

    seed: int
    evaluation: dict[str, Any]
    cycle: dict[str, Any] | None = None

    def scores(self) -> dict[str, Any]:
        """The evaluation's scores, with the cycle-consistency table as ``cycle/<pair>``."""
        scores = dict(self.evaluation)
        if self.cycle is not None:
            scores.update({f"cycle/{k}": self.cycle.get(k) for k in PAIR_TYPES})
        return scores


@dataclass(frozen=True)
class RewardMap:
    """One label's reward map of a task: ``arp reward-map``'s figures per env, its plots."""

    figures: dict[str, dict[str, Any]]
    images: list[Path]

    def image(self, env_id: str) -> Path | None:
        name = f"reward_map_{env_id.replace('/', '_')}.png"
        return next((p for p in self.images if p.name == name), None)


def _values(runs: Sequence[dict[str, Any]], key: str) -> list[float]:
    return [float(r[key]) for r in runs if r.get(key) is not None and not math.isnan(r[key])]


def _mean(runs: Sequence[dict[str, Any]], key: str) -> float | None:
    values = _values(runs, key)
    return float(np.mean(values)) if values else None


def percent(runs: Sequence[dict[str, Any]], key: str, factor: float = 100.0) -> str:
    """Mean ± std over seeds in %, e.g. ``63.3 ± 2.0`` ("n/a": nothing measured)."""
    values = [v * factor for v in _values(runs, key)]
    if not values:
        return "n/a"
    if len(values) == 1:
        return f"{values[0]:.1f}"
    return f"{np.mean(values):.1f} ± {np.std(values):.1f}"


def _paper(paper: dict[str, dict[str, Any]], method: str, task: str, key: str) -> str:
    """The paper's number for a cell, with where it is printed: ``72.36 ± 3.48 (Table 6)``."""
    entry = paper.get(method, {}).get(task, {})
    if key not in entry:
        return "–"
    return f"{entry[key]} ({entry['source']})" if entry.get("source") else str(entry[key])


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def score_tables(scores: dict[str, dict[str, list[dict]]], tasks: list[str], methods: list[str],
                 paper: dict[str, dict[str, Any]]) -> str:
    """The test table (score, goal misgeneralization, paper) and the train table (score,
    paper): expert-normalized scores in %, a row per method, columns per task."""
    test_header, train_header = ["method"], ["method"]
    for task in tasks:
        test_header += [f"{task} test", f"{task} goal misgen.", f"{task} paper"]
        train_header += [f"{task} train", f"{task} paper"]
    test_rows, train_rows = [], []
    for method in methods:
        test_row, train_row = [method], [method]
        for task in tasks:
            runs = scores.get(task, {}).get(method, [])
            test_row += [percent(runs, "test/expert_normalized_score"),
                         percent(runs, MISGENERALIZATION),
                         _paper(paper, method, task, "test")]
            train_row += [percent(runs, "train/expert_normalized_score"),
                          _paper(paper, method, task, "train")]
        test_rows.append(test_row)
        train_rows.append(train_row)
    return "\n\n".join([
        "## Test envs: expert-normalized score (%)", _table(test_header, test_rows),
        "## Train envs: expert-normalized score (%)", _table(train_header, train_rows)])


def outcome_tables(scores: dict[str, dict[str, list[dict]]], tasks: list[str],
                   methods: list[str]) -> str:
    """How the episodes ended (%), where the env says (Pick Up Cup: target lifted, distractor
    lifted, target knocked off, out of moves): a table per such task, a row per method."""
    parts = []
    for task in tasks:
        keys = list(dict.fromkeys(k for runs in scores.get(task, {}).values() for r in runs
                                  for k in r if "/outcome/" in k))
        if keys:
            header = ["method", *(k.replace("/outcome/", " ").replace("_", " ") for k in keys)]
            rows = [[m, *(percent(scores[task].get(m, []), k) for k in keys)] for m in methods]
            parts += [f"## {task}: how the episodes ended (%)", _table(header, rows)]
    return "\n\n".join(parts)


def cycle_tables(scores: dict[str, dict[str, list[dict]]], tasks: list[str], methods: list[str],
                 paper: dict[str, dict[str, Any]]) -> str:
    """Table 5's layout per task with cycle-consistency results: a row per pair type, a
    column per method (ours, then the paper's)."""
    parts = []
    for task in tasks:
        by_method = scores.get(task, {})
        if not any(f"cycle/{PAIR_TYPES[0]}" in r for m in methods for r in by_method.get(m, [])):
            continue  # not measured on this task
        header = ["pair"] + [h for m in methods for h in (m, f"{m} paper")]
        rows = [[CYCLE_ARROWS[pair]] + [cell for m in methods for cell in (
            percent(by_method.get(m, []), f"cycle/{pair}", factor=1.0),
            _paper(paper, m, task, pair))] for pair in PAIR_TYPES]
        parts += [f"## Cycle-consistency of hidden states on {task} test levels (%)",
                  _table(header, rows)]
    return "\n\n".join(parts)


def return_sweep_section(sweeps: dict[str, list[Swept]]) -> str:
    """Success against the target return R_0 where the evaluations swept it (section 3.2;
    the Decision Transformer's target-return plot): per task a row per method and env, the
    success (%) at each quantile with its R_0, and the span (max - min success)."""
    if not sweeps:
        return ""
    parts = ["## Success against the target return R_0 (%)",
             "The levels of each return-conditioned agent played again from R_0 = each quantile "
             "of its label's training returns (R_0 in the label's units, mean over seeds); "
             "span: max - min success over the sweep. A small span: the policy does not read "
             "its return. Mean ± std over seeds."]
    for task, found in sweeps.items():
        quantiles = sorted({q for s in found for q in s.quantiles})
        header = ["method", "env", *(f"q {q:g}" for q in quantiles), "span"]
        rows = [[s.method, s.env, *(_sweep_cell(s.seeds, q) for q in quantiles),
                 percent(s.seeds, "span")] for s in found]
        parts += [f"### {task}", _table(header, rows)]
    return "\n\n".join([*parts, "![success against the target return](return_sweep.png)"])


def _sweep_cell(seeds: Sequence[dict[str, float]], quantile: float) -> str:
    """``42.0 ± 3.0 (R_0 0.95)``: success (%) and the mean R_0 at one quantile."""
    return (f"{percent(seeds, success_key(quantile))} "
            f"(R_0 {_fmt(_mean(seeds, start_key(quantile)))})")


def parse_order(order: str) -> tuple[list[str], list[str]]:
    """``"ARP-DT+ >= ARP-DT > InstructRL"`` -> (methods, relations)."""
    parts = re.split(r"\s+(>=|<=|>|<)\s+", order.strip())
    return parts[0::2], parts[1::2]


def check_ordering(scores: dict[str, dict[str, list[dict]]], ordering: dict[str, Any],
                   task: str) -> tuple[str, str]:
    """(verdict, the numbers): "holds" / "does not hold" / "n/a" for one task."""
    names, relations = parse_order(ordering["order"])
    metric = ordering.get("metric", DEFAULT_METRIC)
    means = [_mean(scores.get(task, {}).get(name, []), metric) for name in names]
    numbers = " ".join(
        [f"{names[0]} {_fmt(means[0])}"]
        + [f"{rel} {name} {_fmt(m)}" for rel, name, m in zip(relations, names[1:], means[1:],
                                                               strict=True)])
    if any(m is None for m in means):
        return "n/a (not measured)", numbers
    # scores are fractions of episodes: compare the means, not their float32 rounding noise
    rounded = [round(m, 6) for m in means]
    holds = all(bool(RELATIONS[rel](a, b))
                for rel, a, b in zip(relations, rounded[:-1], rounded[1:], strict=True))
    return ("holds" if holds else "does not hold"), numbers


def gaps_within_spread(scores: dict[str, dict[str, list[dict]]], ordering: dict[str, Any],
                       task: str) -> list[str]:
    """The ordering's steps whose two means lie closer than the larger of their seed stds
    (``ARP-DT 0.267 > InstructRL 0.257, gap 0.010 against std 0.029``): at these seeds such
    a step, holding or not, is a tie."""
    names, relations = parse_order(ordering["order"])
    metric = ordering.get("metric", DEFAULT_METRIC)
    values = [_values(scores.get(task, {}).get(name, []), metric) for name in names]
    close = []
    for i, rel in enumerate(relations):
        (a, b), (x, y) = names[i : i + 2], values[i : i + 2]
        if len(x) < 2 or len(y) < 2:
            continue  # one seed has no spread to compare with
        mean_a, mean_b = np.mean(x), np.mean(y)
        gap, spread = abs(mean_a - mean_b), max(np.std(x), np.std(y))
        if gap < spread:
            close.append(f"{a} {_fmt(mean_a)} {rel} {b} {_fmt(mean_b)}, gap "
                         f"{_fmt(gap)} against std {_fmt(spread)}")
    return close


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def orderings_section(scores: dict[str, dict[str, list[dict]]], orderings: list[dict[str, Any]],
                      tasks: list[str], reward_maps: dict[str, dict[str, RewardMap]]) -> str:
    """Each stated ordering per task, with the numbers and the steps that are ties at these
    seeds; where it does not hold, the test goal-misgeneralization rates and the reward
    maps' figures that may explain it."""
    lines = ["## The paper's orderings, measured (means over seeds)"]
    for ordering in orderings:
        names, _ = parse_order(ordering["order"])
        metric = ordering.get("metric", DEFAULT_METRIC)
        lines.append(f"- **{ordering.get('claim', ordering['order'])}** ({metric}):")
        for task in ordering.get("tasks") or tasks:
            verdict, numbers = check_ordering(scores, ordering, task)
            lines.append(f"  - {task}: {numbers}: **{verdict}**")
            if close := gaps_within_spread(scores, ordering, task):
                lines.append(f"    - within one seed std (a tie at these seeds): "
                             f"{'; '.join(close)}")
            if verdict == "does not hold":
                by_method = scores.get(task, {})
                rates = ", ".join(f"{n} {_fmt(_mean(by_method.get(n, []), MISGENERALIZATION))}"
                                  for n in names)
                lines.append(f"    - test goal misgeneralization: {rates}")
                if maps := reward_map_summary(reward_maps.get(task, {})):
                    lines.append(f"    - reward maps: {maps}")
    return "\n".join(lines)


def reward_map_summary(maps: dict[str, RewardMap]) -> str:
    """``arp: MazeI-test Spearman 0.01; ...``: each label's figures per env, in one line."""
    parts = []
    for label, reward_map in maps.items():
        for env_id, result in reward_map.figures.items():
            auc = result.get("goal_vs_distractor_auc")
            parts.append(f"{label} on {env_id}: Spearman {_fmt(result.get('spearman'))}"
                         + ("" if auc is None else f", goal-vs-distractor AUC {_fmt(auc)}"))
    return "; ".join(parts)


def reward_map_section(reward_maps: dict[str, dict[str, RewardMap]], folder: Path) -> str:
    parts = []
    for task, maps in reward_maps.items():
        rows, images = [], []
        for label, reward_map in maps.items():
            for env_id, result in reward_map.figures.items():
                auc = result.get("goal_vs_distractor_auc")
                rows.append([label, env_id, _fmt(result.get("spearman")), _fmt(auc)])
                if (png := reward_map.image(env_id)) is not None:
                    images.append(f"![{label} {env_id}]({os.path.relpath(png, folder)})")
        if rows:
            parts += [f"### {task}", _table(["label", "env", "Spearman", "goal-vs-distractor AUC"],
                                            rows), "\n".join(images)]
    if not parts:
        return ""
    return "\n\n".join(["## Reward maps (reward against minus the distance to the goal; "
                        "CoinRun: against minus the steps left)", *parts])


def scores_figure(scores: dict[str, dict[str, list[dict]]], tasks: list[str]):
    """Bars with error bars (std over seeds): expert-normalized score per method, train and
    test, one panel per task."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(tasks), figsize=(4.5 * len(tasks), 3.5), dpi=100,
                             squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        draw_scores(ax, scores.get(task, {}))
        ax.set_title(task, fontsize=10)
    fig.tight_layout()
    return fig


def csv_rows(scores: dict[str, dict[str, list[dict]]]) -> list[str]:
    keys = [f"{e}/{m}" for e, m in COLUMNS] + [f"cycle/{p}" for p in PAIR_TYPES]
    rows = ["task,method,seed," + ",".join(keys)]
    for task, by_method in scores.items():
        for method, runs in by_method.items():
            for r in runs:
                rows.append(",".join([task, method, str(r.get("seed"))]
                                     + ["" if r.get(k) is None else str(r[k]) for k in keys]))
    return rows


def diagnostic_note(methods: Sequence[str]) -> str:
    """The warning over the tables where some methods are diagnostics, not methods."""
    if not methods:
        return ""
    return (f"**Diagnostic, not a method: {', '.join(methods)}.** Their rewards read the "
            f"env's privileged state (the oracle: the distance to the instructed goal), in "
            f"the labels and online, which no deployed agent can see; they bound what a "
            f"reward can do through the return-to-go.")


def experiment_report(
    out_dir: str | Path,
    runs: dict[str, dict[str, list[SeedRun]]],
    paper: dict[str, dict[str, Any]] | None = None,
    orderings: list[dict[str, Any]] | None = None,
    reward_maps: dict[str, dict[str, RewardMap]] | None = None,
    title: str = "Results",
    notes: str = "",
    diagnostic: Sequence[str] = (),
) -> str:
    """Write ``report.md``, ``results.csv`` and ``scores.png`` (and ``return_sweep.png``
    where evaluations swept the target return) for ``runs[task][method]``, marking the
    ``diagnostic`` methods (a reward from the env's privileged state); returns the per-task
    tables (the quickstart's layout) for the terminal."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    scores = {task: {m: [r.scores() for r in seeds] for m, seeds in by_method.items()}
              for task, by_method in runs.items()}
    tasks = list(runs)
    methods = list(dict.fromkeys(m for by_method in runs.values() for m in by_method))
    paper, reward_maps = paper or {}, reward_maps or {}
    save_figure_atomic(scores_figure(scores, tasks), folder / "scores.png")
    sweeps = {task: found for task in tasks if (found := swept(scores[task], methods))}
    if sweeps:
        save_figure_atomic(return_sweep_figure(sweeps), folder / "return_sweep.png")
    write_text_atomic(folder / "results.csv", "\n".join(csv_rows(scores)) + "\n")
    per_task = "\n\n".join(f"### {task}\n\n{results_table(scores[task])}" for task in tasks)
    episodes = sorted({r.get("episodes") for by in scores.values() for rs in by.values()
                       for r in rs} - {None})
    seeds = sorted({r.get("seed") for by in scores.values() for rs in by.values()
                    for r in rs} - {None})
    sections = [
        f"# {title}",
        (notes + "\n\n" if notes else "")
        + f"Expert-normalized score = agent success / expert success on the same levels; "
        f"goal misgeneralization = the fraction of test episodes that pursued the wrong goal: "
        f"reached the training goal's place without success, or lifted the distractor cup "
        f"(n/a where the env declares none). Mean ± std (the seeds' spread, not a sample "
        f"estimate) over seeds {', '.join(map(str, seeds))}; "
        f"{', '.join(map(str, episodes))} episodes per env and seed. The paper's numbers (its "
        f"seeds: 3 on Procgen, 4 on Pick Up Cup; ViT-B/16 CLIP, its scale) are given where "
        f"it prints them; '–' where it shows them only in a figure or not at all.",
        diagnostic_note(diagnostic),
        score_tables(scores, tasks, methods, paper),
        "![expert-normalized scores](scores.png)",
        outcome_tables(scores, tasks, methods),
        cycle_tables(scores, tasks, methods, paper),
        return_sweep_section(sweeps),
        orderings_section(scores, orderings or [], tasks, reward_maps) if orderings else "",
        reward_map_section(reward_maps, folder),
        "## Per task: every score (fractions)",
        per_task,
    ]
    text = "\n\n".join(s for s in sections if s) + "\n"
    write_text_atomic(folder / "report.md", text)
    return per_task
