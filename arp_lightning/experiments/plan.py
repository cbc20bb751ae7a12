"""An experiment as jobs, phase by phase: collect, label (+ pretrain a representation),
fine-tune + relabel, fit + evaluate (+ cycle-consistency and reward maps). Each job's key
covers its settings and the results it depends on, so changing a config file, a scale or an
upstream output reruns exactly the jobs it affects (:mod:`.stage_jobs` makes each job).
Evaluations, cycle-consistency and reward maps also keep their results in the ledger
(:mod:`.ledger`), which makes them done whatever is left of the rest. An env that two tasks
score with the same agent and settings, or map with the same reward (CoinRun-bluegem's
training env is CoinRun's), is played once, by the first task of the file, and both tasks
read that record.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from arp_lightning.errors import ConfigError
from arp_lightning.experiments.design import Experiment
from arp_lightning.experiments.spec import BASE_LABEL, Dataset, Method, Task
from arp_lightning.experiments.stage_jobs import (
    Context,
    collect_job,
    cycle_job,
    evaluate_job,
    evaluation_settings,
    finetune_job,
    fit_job,
    label_job,
    pretrain_job,
    relabel_job,
    reward_map_job,
    sensitivity_job,
)
from arp_lightning.pipeline import Job

Phase = tuple[str, list[Job]]  # a title and its jobs


@dataclass
class Run:
    """One method trained with one seed on one task's dataset, scored on that task:
    ``evaluations[env name]`` is the job whose record holds the scores on that env."""

    task: Task
    method: Method
    seed: int
    evaluations: dict[str, Job]
    cycle: Job | None
    sensitivity: Job | None


@dataclass
class Plan:
    phases: list[Phase] = field(default_factory=list)
    runs: list[Run] = field(default_factory=list)
    # task -> label -> the jobs that map its envs, each with the ids of those it maps for it
    reward_maps: dict[str, dict[str, list[tuple[Job, list[str]]]]] = field(default_factory=dict)
    diagnostic_labels: frozenset[str] = frozenset()  # their rewards read the env's state

    @property
    def jobs(self) -> list[Job]:
        return [job for _, phase in self.phases for job in phase]

    @property
    def diagnostic_methods(self) -> list[str]:
        """The methods trained on a diagnostic label (the oracle's), in plan order."""
        return list(dict.fromkeys(run.method.name for run in self.runs
                                  if run.method.label in self.diagnostic_labels))


def build_plan(experiment: Experiment, ctx: Context, whole: Experiment | None = None) -> Plan:
    """Every job of the experiment, a share of the ``whole`` file's (None: the experiment
    is the whole file), in its phase: per dataset the collections, the labels (chained: one
    writer per store at a time), the fine-tunings and relabels; per task, method and seed the
    fit (shared by tasks on one dataset), evaluation (an env shared with an earlier task of
    the file: that task's), cycle-consistency and, for a return-conditioned method, the
    return sensitivity (one per agent); per task and label a reward map."""
    builder = _Builder(experiment, ctx, whole or experiment)
    for dataset in builder.datasets:
        builder.collect_and_label(dataset)
    for task in experiment.tasks:
        if task.pretrain is not None:
            builder.pretrain(task)
    for task in experiment.tasks:
        builder.finetune(task)
    for dataset in builder.datasets:
        builder.relabel(dataset)
    for task in experiment.tasks:
        builder.fit_and_score(task)
    return Plan(_titled(builder, experiment, ctx), builder.runs, builder.reward_maps,
                frozenset(lb.name for lb in experiment.labels if lb.diagnostic))


class _Builder:
    """The jobs of a plan as they are made, phase by phase, and the jobs later ones depend
    on: each dataset's collections, each (dataset, label)'s label and fine-tuning."""

    def __init__(self, experiment: Experiment, ctx: Context, whole: Experiment) -> None:
        self.experiment, self.ctx, self.whole = experiment, ctx, whole
        self.datasets = list({t.dataset.name: t.dataset for t in experiment.tasks}.values())
        self.phases: dict[str, list[Job]] = {k: [] for k in ("collect", "label", "finetune",
                                                              "fit")}
        self.collects: dict[str, list[Job]] = {}
        self.labels: dict[tuple[str, str], Job] = {}
        self.last_label: dict[str, Job | None] = {}
        self.pretrains: dict[str, Job] = {}
        self.finetunes: dict[tuple[str, str], Job] = {}
        self.runs: list[Run] = []
        self.reward_maps: dict[str, dict[str, list[tuple[Job, list[str]]]]] = {}
        self._by_marker: dict[Path, Job] = {}

    def keep(self, phase: str, job: Job, owner: str | None = None) -> Job:
        """``job`` in its phase once; with an ``owner`` (``tasks.<task>``), one job per
        output, and two different settings for one output (two tasks training the same
        agent differently) are refused."""
        if owner is not None:
            known = self._by_marker.setdefault(job.marker, job)
            if known is not job and json.dumps(known.settings, default=str) != json.dumps(
                    job.settings, default=str):
                raise ConfigError(f"{owner}: '{job.name}' is made by two tasks with different "
                                  "settings; give one of them its own `dataset` name")
            job = known
        if job not in self.phases[phase]:
            self.phases[phase].append(job)
        return job

    def collect_and_label(self, dataset: Dataset) -> None:
        """The dataset's collections (the training split first: its instruction is the
        task's) and its labels with the frozen encoder, one after another."""
        self.collects[dataset.name] = [
            self.keep("collect", collect_job(dataset, split))
            for split in sorted(dataset.splits, key=lambda split: split != "train")]
        caches = self.experiment.caches[dataset.name]
        previous: Job | None = None
        for lb in self.experiment.labels:
            if lb.finetune is None:
                options = {**lb.options, **(caches if lb.name == BASE_LABEL else {})}
                previous = self.keep("label", label_job(
                    dataset, lb, self.ctx, self.collects[dataset.name],
                    [previous] if previous else [], options))
                self.labels[dataset.name, lb.name] = previous
        self.last_label[dataset.name] = previous

    def pretrain(self, task: Task) -> None:
        """The task's representation, once per dataset (tasks sharing it must agree)."""
        last = self.last_label[task.dataset.name]
        self.pretrains[task.dataset.name] = self.keep("label", pretrain_job(
            task, self.ctx, self.collects[task.dataset.name], [last] if last else []),
            f"tasks.{task.name}")

    def finetune(self, task: Task) -> None:
        """The task's CLIP-Adapters of every fine-tuned label, once per dataset (tasks
        sharing it must agree)."""
        dataset = task.dataset
        for lb in self.experiment.labels:
            if lb.finetune is not None:
                self.finetunes[dataset.name, lb.name] = self.keep("finetune", finetune_job(
                    task, lb, self.ctx, self.collects[dataset.name]), f"tasks.{task.name}")

    def relabel(self, dataset: Dataset) -> None:
        """The dataset's fine-tuned labels, one after another once its tunings are done."""
        tuned = [lb for lb in self.experiment.labels if lb.finetune is not None]
        previous: Job | None = None
        for lb in tuned:
            tuning = self.finetunes[dataset.name, lb.name]
            after = [self.finetunes[dataset.name, t.name] for t in tuned] + (
                [previous] if previous else [])
            previous = self.keep("finetune", relabel_job(
                dataset, lb, self.ctx, self.collects[dataset.name], tuning, after))
            self.labels[dataset.name, lb.name] = previous

    def fit_and_score(self, task: Task) -> None:
        """Per method and seed the fit, its evaluation and cycle-consistency on ``task``;
        per label of a frame reward a reward map."""
        config, owner = self.ctx.config, f"tasks.{task.name}"
        for method in self.experiment.methods[task.name]:
            labelled = [self.labels[task.dataset.name, method.label]]
            if method.data.get("features") and method.label != BASE_LABEL:
                labelled.append(self.labels[task.dataset.name, BASE_LABEL])  # its caches
            if task.pretrain is not None:
                labelled.append(self.pretrains[task.dataset.name])
            for seed in config.seeds:
                run_dir = self.ctx.runs / task.dataset.slug / method.slug / f"seed_{seed}"
                fit = self.keep("fit", fit_job(task, method, seed, run_dir, self.ctx, labelled),
                                owner)
                evaluations = self.evaluations(task, method, seed, run_dir, fit)
                cycle = (self.keep("fit", cycle_job(task, method, seed, run_dir, self.ctx, fit))
                         if config.cycle is not None else None)
                sensitivity = (self.keep("fit", sensitivity_job(task, method, seed, run_dir,
                                                                self.ctx, fit), owner)
                               if config.return_sensitivity and method.reads_return else None)
                self.runs.append(Run(task, method, seed, evaluations, cycle, sensitivity))
        if config.reward_map_levels > 0:
            players, owners = self.players(task, lambda other: json.dumps(
                other.scoring_expert, default=str))
            for lb in (lb for lb in self.experiment.labels if not lb.diagnostic):
                tuning = self.finetunes.get((task.dataset.name, lb.name))
                self.reward_maps.setdefault(task.name, {})[lb.name] = [
                    (self.keep("fit", reward_map_job(other, lb, self.ctx, tuning, envs), owner),
                     [task.envs[env] for env, player in owners.items() if player == name])
                    for name, (other, envs) in players.items()]

    def evaluations(self, task: Task, method: Method, seed: int, run_dir: Path,
                    fit: Job) -> dict[str, Job]:
        """Per env of ``task``, the job that scores the agent on it (:meth:`players`): the
        same agent (its dataset, the method, the seed) and the same
        :func:`evaluation_settings` but for ``hparams`` (which only label TensorBoard)."""
        methods = {other: m for other, ms in self.whole.methods.items() for m in ms
                   if m.name == method.name}

        def settings(other: Task) -> str | None:
            if other.name not in methods:
                return None
            shared = evaluation_settings(other, methods[other.name], seed, self.ctx)
            return json.dumps({k: v for k, v in shared.items() if k != "hparams"}, default=str)

        players, owners = self.players(task, settings)
        jobs = {name: self.keep("fit", evaluate_job(other, methods[name], seed, run_dir,
                                                    self.ctx, fit, envs), f"tasks.{task.name}")
                for name, (other, envs) in players.items()}
        return {env: jobs[name] for env, name in owners.items()}

    def players(self, task: Task, settings: Callable[[Task], str | None]
                ) -> tuple[dict[str, tuple[Task, dict[str, str]]], dict[str, str]]:
        """Who plays each env of ``task``: the first task of the whole file, up to ``task``,
        on its dataset and with its ``settings`` (None: a task that does not play), that has
        the env. Returns those tasks, each with the envs it is the first to play
        (``{task name: (task, {env name: id})}``), and ``{env name: task name}``."""
        shared: dict[str, tuple[Task, str]] = {}
        for other in self.whole.tasks:
            if other.dataset == task.dataset and (own := settings(other)) is not None:
                shared[other.name] = (other, own)
            if other.name == task.name:
                break
        first: dict[tuple[str, str, str], str] = {}  # (env name, id, settings) -> task name
        for name, (other, own) in shared.items():
            for env, env_id in other.envs.items():
                first.setdefault((env, env_id, own), name)
        mine = shared[task.name][1]
        owners = {env: first[env, env_id, mine] for env, env_id in task.envs.items()}
        players = {name: (shared[name][0], {env: env_id
                                            for env, env_id in shared[name][0].envs.items()
                                            if first[env, env_id, mine] == name})
                   for name in dict.fromkeys(owners.values())}
        return players, owners


def _titled(builder: _Builder, experiment: Experiment, ctx: Context) -> list[Phase]:
    """The phases with their titles, those without jobs (fine-tuning) left out."""
    phases = builder.phases
    labelling = "label rewards and returns (and cache policy features)"
    if builder.pretrains:
        labelling += "; pretrain representations"
    titled = [("collect expert demonstrations", phases["collect"]), (labelling, phases["label"])]
    methods = experiment.every_method
    if phases["finetune"]:
        tuned = {lb.name for lb in experiment.labels if lb.finetune is not None}
        users = dict.fromkeys(m.name for m in methods if m.label in tuned)  # ARP-DT+, ...
        titled.append((f"fine-tune CLIP-Adapters with VIP + IDM and relabel "
                       f"({', '.join(users)})", phases["finetune"]))
    titled.append((f"fit and evaluate {', '.join(dict.fromkeys(m.name for m in methods))} on "
                   f"{', '.join(t.name for t in experiment.tasks)} (seeds "
                   f"{', '.join(map(str, ctx.config.seeds))}; {ctx.slots} at a time)",
                   phases["fit"]))
    return titled
