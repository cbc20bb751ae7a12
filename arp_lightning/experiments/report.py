"""An experiment's report in the paper's layout (section 4): a row per method, a column per
task, train and test expert-normalized scores (mean ± std over seeds, in %), the
goal-misgeneralization rate beside test success, the paper's numbers where it has them,
cycle-consistency (Table 3's layout, and its picture of the hidden states), the return
sensitivity, success against the target return where it was swept, reward maps, and each
stated ordering checked (holds, does not hold, a tie at these seeds), with what may explain
those that fail beside them.

Inputs are results (``arp experiment`` reads them from its ledger): per (task, method) the
evaluation scores (and cycle-consistency table, return sensitivity) of every seed, per task
and label a reward map's figures and plots. Writes ``report.md``, ``results.csv`` and
``scores.png`` (and ``return_sweep.png``, ``cycle_<task>.png``) into one folder.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arp_lightning.atomic import save_figure_atomic, write_text_atomic
from arp_lightning.evaluation.cycle_consistency import PAIR_TYPES
from arp_lightning.experiments.cost_report import cost_section
from arp_lightning.experiments.cycle_report import cycle_figures, cycle_tables
from arp_lightning.experiments.orderings import (
    DEFAULT_METRIC,
    check_ordering,
    gaps_within_spread,
    ordering_verdict,
    parse_order,
)
from arp_lightning.experiments.seed_stats import fmt, markdown_table, mean, paper_cell, percent
from arp_lightning.experiments.sensitivity_report import (
    SENSITIVITY,
    sensitivity_line,
    sensitivity_tables,
)
from arp_lightning.experiments.sweep_report import (
    Swept,
    return_sweep_figure,
    start_key,
    success_key,
    swept,
)
from arp_lightning.stages.report import COLUMNS, csv_text, draw_scores, results_table

MISGENERALIZATION = "test/goal_misgeneralization"


@dataclass(frozen=True)
class SeedRun:
    """One seed's results for one (task, method): ``arp evaluate``'s scores, ``arp
    cycle``'s table and the agent's ``arp return-sensitivity``."""

    seed: int
    evaluation: dict[str, Any]
    cycle: dict[str, Any] | None = None
    sensitivity: dict[str, dict[str, float]] | None = None

    def scores(self) -> dict[str, Any]:
        """The evaluation's scores, with the cycle-consistency table as ``cycle/<pair>`` and
        the return sensitivity as ``return_sensitivity/<variant>/<distance>``."""
        scores = dict(self.evaluation)
        if self.cycle is not None:
            scores.update({f"cycle/{k}": self.cycle.get(k) for k in PAIR_TYPES})
        for variant, distances in (self.sensitivity or {}).items():
            scores.update({f"{SENSITIVITY}/{variant}/{k}": v for k, v in distances.items()})
        return scores


@dataclass(frozen=True)
class RewardMap:
    """One label's reward map of a task: ``arp reward-map``'s figures per env, its plots."""

    figures: dict[str, dict[str, Any]]
    images: list[Path]

    def image(self, env_id: str) -> Path | None:
        return next((p for p in self.images if p.name == _image_name(env_id)), None)

    def only(self, env_ids: list[str]) -> RewardMap:
        """This map on ``env_ids`` alone."""
        names = {_image_name(env_id) for env_id in env_ids}
        return RewardMap({k: v for k, v in self.figures.items() if k in env_ids},
                         [p for p in self.images if p.name in names])


def _image_name(env_id: str) -> str:
    return f"reward_map_{env_id.replace('/', '_')}.png"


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
                         paper_cell(paper, method, task, "test")]
            train_row += [percent(runs, "train/expert_normalized_score"),
                          paper_cell(paper, method, task, "train")]
        test_rows.append(test_row)
        train_rows.append(train_row)
    return "\n\n".join([
        "## Test envs: expert-normalized score (%)", markdown_table(test_header, test_rows),
        "## Train envs: expert-normalized score (%)", markdown_table(train_header, train_rows)])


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
            parts += [f"## {task}: how the episodes ended (%)", markdown_table(header, rows)]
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
        parts += [f"### {task}", markdown_table(header, rows)]
    return "\n\n".join([*parts, "![success against the target return](return_sweep.png)"])


def _sweep_cell(seeds: Sequence[dict[str, float]], quantile: float) -> str:
    """``42.0 ± 3.0 (R_0 0.95)``: success (%) and the mean R_0 at one quantile."""
    return (f"{percent(seeds, success_key(quantile))} "
            f"(R_0 {fmt(mean(seeds, start_key(quantile)))})")


def orderings_section(scores: dict[str, dict[str, list[dict]]], orderings: list[dict[str, Any]],
                      tasks: list[str], reward_maps: dict[str, dict[str, RewardMap]]) -> str:
    """Each stated ordering per task, with the numbers, its verdict (holds, does not hold, a
    tie at these seeds) and the steps that are ties; where it does not hold, beside it what
    may explain it: the methods' return sensitivity, their test goal-misgeneralization
    rates and the reward maps' figures."""
    lines = ["## The paper's orderings, measured (means over seeds)"]
    for ordering in orderings:
        names, _ = parse_order(ordering["order"])
        metric = ordering.get("metric", DEFAULT_METRIC)
        lines.append(f"- **{ordering.get('claim', ordering['order'])}** ({metric}):")
        for task in ordering.get("tasks") or tasks:
            verdict = ordering_verdict(scores, ordering, task)
            _, numbers = check_ordering(scores, ordering, task)
            lines.append(f"  - {task}: {numbers}: **{verdict}**")
            if close := gaps_within_spread(scores, ordering, task):
                lines.append(f"    - within one seed std: {'; '.join(close)}")
            if verdict == "holds" or verdict.startswith("n/a"):
                continue
            by_method = scores.get(task, {})
            if sensitivity := sensitivity_line(by_method, names):
                lines.append(f"    - return sensitivity (another window's R_t): {sensitivity}")
            rates = ", ".join(f"{n} {fmt(mean(by_method.get(n, []), MISGENERALIZATION))}"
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
            parts.append(f"{label} on {env_id}: Spearman {fmt(result.get('spearman'))}"
                         + ("" if auc is None else f", goal-vs-distractor AUC {fmt(auc)}"))
    return "; ".join(parts)


def reward_map_section(reward_maps: dict[str, dict[str, RewardMap]], folder: Path) -> str:
    parts = []
    for task, maps in reward_maps.items():
        rows, images = [], []
        for label, reward_map in maps.items():
            for env_id, result in reward_map.figures.items():
                auc = result.get("goal_vs_distractor_auc")
                rows.append([label, env_id, fmt(result.get("spearman")), fmt(auc)])
                if (png := reward_map.image(env_id)) is not None:
                    images.append(f"![{label} {env_id}]({os.path.relpath(png, folder)})")
        if rows:
            header = ["label", "env", "Spearman", "goal-vs-distractor AUC"]
            parts += [f"### {task}", markdown_table(header, rows), "\n".join(images)]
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


def results_csv(scores: dict[str, dict[str, list[dict]]]) -> str:
    """``results.csv``: a row per task, method and seed."""
    keys = [f"{e}/{m}" for e, m in COLUMNS] + [f"cycle/{p}" for p in PAIR_TYPES]
    return csv_text(["task", "method", "seed", *keys],
                    ([task, method, str(r.get("seed")),
                      *("" if r.get(k) is None else r[k] for k in keys)]
                     for task, by_method in scores.items()
                     for method, runs in by_method.items() for r in runs))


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
    costs: Sequence[dict[str, Any]] = (),
) -> str:
    """Write ``report.md``, ``results.csv`` and ``scores.png`` (and ``return_sweep.png``
    where evaluations swept the target return) for ``runs[task][method]``, marking the
    ``diagnostic`` methods (a reward from the env's privileged state) and stating the wall
    time and machines of the records' jobs (``costs``: the ledger's entries); returns the
    per-task tables (the quickstart's layout) for the terminal."""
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
    write_text_atomic(folder / "results.csv", results_csv(scores))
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
        cycle_tables(scores, tasks, methods, paper, cycle_figures(runs, folder)),
        sensitivity_tables(scores, tasks, methods),
        return_sweep_section(sweeps),
        orderings_section(scores, orderings or [], tasks, reward_maps) if orderings else "",
        reward_map_section(reward_maps, folder),
        "## Per task: every score (fractions)",
        per_task,
        cost_section(list(costs)),
    ]
    text = "\n\n".join(s for s in sections if s) + "\n"
    write_text_atomic(folder / "report.md", text)
    return per_task
