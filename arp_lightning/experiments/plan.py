"""An experiment as jobs, phase by phase: collect, label (+ pretrain a representation),
fine-tune + relabel, fit + evaluate (+ cycle-consistency and reward maps). Each job's key
covers its settings and the results it depends on, so changing a config file, a scale or an
upstream output reruns exactly the jobs it affects.

Layout: stores in ``<data>/<dataset>/<split>.h5``; per dataset ``<out>/<dataset>/`` holds the
label reports, the fine-tuned adapters (``finetune_<label>/``), a pretrained representation
(``pretrain/``, where the task has one) and one TensorBoard run per
method and seed (``<method>/seed_<n>/``), inside which every task scored with that agent
has its folder (``<task>/evaluation.json``, ``cycle_consistency.json``, TensorBoard events).
Reward maps go to ``<out>/reward_maps/<task>/<label>/``. Evaluations, cycle-consistency
and reward maps also keep their results in the ledger (:mod:`.ledger`), which makes them
done whatever is left of the rest.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arp_lightning.errors import ConfigError
from arp_lightning.experiments import steps
from arp_lightning.experiments.ledger import Ledger
from arp_lightning.experiments.spec import (
    BASE_LABEL,
    Dataset,
    Label,
    Method,
    Task,
    label_caches,
)
from arp_lightning.pipeline import Job, file_digest
from arp_lightning.registry import EXPERTS
from arp_lightning.stages.collect import expert_record


@dataclass(frozen=True)
class Settings:
    """The scale and machine settings every job shares (see ``arp experiment``)."""

    out: Path
    ledger: Ledger
    mini_clip_checkpoint: str | None
    seeds: list[int]
    finetune_epochs: int
    max_epochs: int
    max_steps: int | None
    checkpoint_every: int
    num_workers: int
    eval_episodes: int
    eval_batch_size: int
    eval_env_kwargs: dict[str, Any] | None
    cycle: dict[str, Any] | None
    reward_map_levels: int
    accelerator: str
    cache_dir: str | None
    encoder_fingerprint: str
    jobs: int


@dataclass
class Run:
    """One method trained with one seed on one task's dataset, scored on that task."""

    task: Task
    method: Method
    seed: int
    evaluate: Job
    cycle: Job | None


@dataclass
class Plan:
    phases: list[tuple[str, list[Job]]] = field(default_factory=list)
    runs: list[Run] = field(default_factory=list)
    reward_maps: dict[str, dict[str, Job]] = field(default_factory=dict)

    @property
    def jobs(self) -> list[Job]:
        return [job for _, phase in self.phases for job in phase]


def with_mini_clip(spec: dict[str, Any], checkpoint: str | None) -> dict[str, Any]:
    """An encoder spec (or a policy spec holding one) pointed at the given mini-CLIP weights
    (None: as the config has it, the shipped weights by default)."""
    if checkpoint is None:
        return spec
    if spec.get("name") == "mini_clip":
        return {**spec, "checkpoint": str(checkpoint)}
    if isinstance(spec.get("encoder"), dict):
        return {**spec, "encoder": with_mini_clip(spec["encoder"], checkpoint)}
    return spec


def _cli(overrides: dict[str, Any]) -> list[str]:
    """``--key=value`` arguments; values other than strings as JSON (which YAML reads)."""
    return [f"--{key}={value if isinstance(value, str) else json.dumps(value)}"
            for key, value in overrides.items()]


class _Jobs:
    """Jobs by marker: one job per output, and two different settings for one output
    (two tasks training the same agent differently) are refused."""

    def __init__(self) -> None:
        self.by_marker: dict[Path, Job] = {}

    def add(self, job: Job, owner: str) -> Job:
        known = self.by_marker.setdefault(job.marker, job)
        if known is not job and json.dumps(known.settings, default=str) != json.dumps(
                job.settings, default=str):
            raise ConfigError(f"{owner}: '{job.name}' is made by two tasks with different "
                              "settings; give one of them its own `dataset` name")
        return known


def build_plan(tasks: list[Task], methods: dict[str, list[Method]], labels: list[Label],
               s: Settings) -> Plan:
    """Every job of the experiment, in its phase: per dataset the collections, the labels
    (chained: one writer per store at a time), the fine-tunings and relabels; per task,
    method (``methods[task]``) and seed the fit (shared by tasks on one dataset),
    evaluation and cycle-consistency; per task and label a reward map."""
    plan, jobs = Plan(), _Jobs()
    encoder = with_mini_clip({"name": "mini_clip"}, s.mini_clip_checkpoint)
    collects, label_jobs, finetunes, last_label = {}, {}, {}, {}
    phase = {k: [] for k in ("collect", "label", "finetune", "fit")}
    datasets = list({t.dataset.name: t.dataset for t in tasks}.values())
    for dataset in datasets:
        collects[dataset.name] = [  # training split first: its instruction is the task's
            _keep(phase["collect"], _collect_job(dataset, split))
            for split in sorted(dataset.splits, key=lambda split: split != "train")]
        caches = label_caches([m for t in tasks if t.dataset == dataset for m in methods[t.name]])
        previous: Job | None = None
        for lb in labels:
            if lb.finetune is None:
                options = {**lb.options, **(caches if lb.name == BASE_LABEL else {})}
                previous = _keep(phase["label"], _label_job(
                    dataset, lb, s, collects[dataset.name], [previous] if previous else [],
                    encoder, options))
                label_jobs[dataset.name, lb.name] = previous
        last_label[dataset.name] = previous
    pretrains = {}
    for task in tasks:
        if task.pretrain is not None:  # once per dataset; tasks sharing it must agree
            after = [last_label[task.dataset.name]] if last_label[task.dataset.name] else []
            pretrains[task.dataset.name] = _keep(phase["label"], jobs.add(
                _pretrain_job(task, s, collects[task.dataset.name], after),
                f"tasks.{task.name}"))
    for task in tasks:
        dataset = task.dataset
        for lb in labels:
            if lb.finetune is not None:  # once per dataset; tasks sharing it must agree
                finetunes[dataset.name, lb.name] = _keep(phase["finetune"], jobs.add(
                    _finetune_job(task, lb, s, collects[dataset.name], encoder),
                    f"tasks.{task.name}"))
    for dataset in datasets:
        previous = None
        tuned = [lb for lb in labels if lb.finetune is not None]
        for lb in tuned:
            tuning = finetunes[dataset.name, lb.name]
            after = [finetunes[dataset.name, t.name] for t in tuned] + (
                [previous] if previous else [])
            previous = _keep(phase["finetune"], _relabel_job(dataset, lb, s,
                                                             collects[dataset.name], tuning,
                                                             after))
            label_jobs[dataset.name, lb.name] = previous
    for task in tasks:
        for method in methods[task.name]:
            labelled = [label_jobs[task.dataset.name, method.label]]
            if method.data.get("features") and method.label != BASE_LABEL:
                labelled.append(label_jobs[task.dataset.name, BASE_LABEL])  # writes the caches
            if task.pretrain is not None:
                labelled.append(pretrains[task.dataset.name])
            for seed in s.seeds:
                run_dir = s.out / _dir(task.dataset) / method.slug / f"seed_{seed}"
                fit_job = _keep(phase["fit"], jobs.add(_fit_job(
                    task, method, seed, run_dir, s, labelled), f"tasks.{task.name}"))
                evaluate = _keep(phase["fit"], _evaluate_job(task, method, seed, run_dir, s,
                                                             fit_job))
                cycle = (_keep(phase["fit"], _cycle_job(task, method, seed, run_dir, s, fit_job))
                         if s.cycle is not None else None)
                plan.runs.append(Run(task, method, seed, evaluate, cycle))
        if s.reward_map_levels > 0:
            for lb in labels:
                tuning = finetunes.get((task.dataset.name, lb.name))
                job = _keep(phase["fit"], _reward_map_job(task, lb, s, encoder, tuning))
                plan.reward_maps.setdefault(task.name, {})[lb.name] = job
    labelling = "label rewards and returns (and cache policy features)"
    if pretrains:
        labelling += "; pretrain representations"
    plan.phases = [("collect expert demonstrations", phase["collect"]), (labelling, phase["label"])]
    names = dict.fromkeys(m.name for task in tasks for m in methods[task.name])
    if phase["finetune"]:
        tuned = {lb.name for lb in labels if lb.finetune is not None}
        users = dict.fromkeys(m.name for task in tasks for m in methods[task.name]
                              if m.label in tuned)  # ARP-DT+, ARP-RSSM+, the ablations
        plan.phases.append((f"fine-tune CLIP-Adapters with VIP + IDM and relabel "
                            f"({', '.join(users)})", phase["finetune"]))
    plan.phases.append((f"fit and evaluate {', '.join(names)} on "
                        f"{', '.join(t.name for t in tasks)} (seeds "
                        f"{', '.join(map(str, s.seeds))}; {s.jobs} at a time)", phase["fit"]))
    return plan


def _keep(phase: list[Job], job: Job) -> Job:
    if job not in phase:
        phase.append(job)
    return job


def _dir(dataset: Dataset) -> str:
    return dataset.dir.name


def _markers(dataset: Dataset) -> Path:
    return dataset.dir / "markers"


def _collect_job(dataset: Dataset, split: str) -> Job:
    settings = dict(dataset.splits[split])
    # only where they are set, so that the settings (and the ledgers' fingerprints) of the
    # datasets that set neither stay what they were
    extra = expert_record(EXPERTS.build(dataset.expert))
    if dataset.keep_failures:
        extra["keep_failures"] = True
    return Job(
        name=f"collect {_dir(dataset)}/{split}", marker=_markers(dataset) / f"collect_{split}.json",
        settings=[dataset.env, dataset.expert, dataset.env_kwargs, split, settings,
                  steps.VERSIONS["collect"], *([extra] if extra else [])],
        fn=steps.collect_split,
        args=lambda _: (str(dataset.dir), dataset.env, dataset.expert, dataset.env_kwargs, split,
                        settings, dataset.keep_failures))


def _label_job(dataset: Dataset, lb: Label, s: Settings, collects: list[Job], after: list[Job],
               encoder: dict[str, Any], options: dict[str, Any]) -> Job:
    report = s.out / _dir(dataset) / f"label_{lb.name}"
    return Job(
        name=f"label {_dir(dataset)} {lb.name}", marker=_markers(dataset) / f"label_{lb.name}.json",
        settings=[lb.name, options, encoder, s.encoder_fingerprint, str(report),
                  steps.VERSIONS["label"]],
        fn=steps.label_stores, deps=collects, after=after,
        args=lambda _: (dataset.stores, lb.name, encoder, options, str(report)))


def _finetune_job(task: Task, lb: Label, s: Settings, collects: list[Job],
                  encoder: dict[str, Any]) -> Job:
    """CLIP-Adapters for label ``lb``: the task's fine-tuning config with the label's
    overrides (an ablation: ``model.init_args.beta: 0``; from random weights: ``encoder``)."""
    dataset = task.dataset
    run = s.out / _dir(dataset) / f"finetune_{lb.name}"
    overrides = {"trainer.max_epochs": s.finetune_epochs, "trainer.accelerator": s.accelerator}
    if s.mini_clip_checkpoint is not None:
        overrides["model.init_args.encoder"] = encoder

    def args(results: list[dict[str, Any]]) -> tuple:
        instruction = {"model.init_args.instruction": results[0]["instruction"]}
        return (task.finetune, str(run), dataset.store("train"), dataset.store("val"),
                _cli({**overrides, **instruction, **(lb.finetune or {})}))

    return Job(
        name=f"fine-tune {_dir(dataset)} {lb.name}", marker=run.parent / f"finetune_{lb.name}.json",
        settings=[file_digest(task.finetune), overrides, lb.finetune, s.encoder_fingerprint,
                  steps.VERSIONS["finetune"]],
        fn=steps.finetune, deps=collects, fresh=run,
        log=run.parent / f"finetune_{lb.name}.log", args=args)


def _relabel_job(dataset: Dataset, lb: Label, s: Settings, collects: list[Job], tuning: Job,
                 after: list[Job]) -> Job:
    report = s.out / _dir(dataset) / f"label_{lb.name}"
    return Job(
        name=f"label {_dir(dataset)} {lb.name}", marker=_markers(dataset) / f"label_{lb.name}.json",
        settings=[lb.name, lb.options, str(report), steps.VERSIONS["label"]],
        fn=steps.label_stores,
        deps=[*collects, tuning], after=after,
        args=lambda results: (dataset.stores, lb.name,
                              {"name": "adapter", "checkpoint": results[-1]["ckpt"]},
                              lb.options, str(report)))


def fit_arguments(task: Task, method: Method, seed: int, run_dir: Path, s: Settings,
                  instruction: str | None) -> list[str]:
    """``arp fit`` arguments: the method's config with the task's data, instruction and lambda
    (paper appendix A: 0.01 CoinRun, 0.001 Maze) and its pretrained representation's
    checkpoint, then the method's overrides (the experiment's, the task's and its own); the
    policy's encoders point at the experiment's mini-CLIP."""
    overrides: dict[str, Any] = {}
    if "instruction" in method.model and instruction is not None:
        overrides["model.init_args.instruction"] = instruction
    has_return_head = (method.model.get("conditioning", "return") == "return"
                       and (method.model.get("return_weight") or 0) > 0)
    if task.return_weight is not None and has_return_head:
        overrides["model.init_args.return_weight"] = task.return_weight
    if task.pretrain is not None:
        overrides[task.pretrain.into] = str(pretrained_checkpoint(task, s))
    overrides.update(method.overrides)
    for key in ("obs_encoder", "text_encoder"):
        spec = overrides.get(f"model.init_args.{key}", method.model.get(key))
        if isinstance(spec, dict):
            overrides[f"model.init_args.{key}"] = with_mini_clip(spec, s.mini_clip_checkpoint)
    return [
        "fit", *[arg for config in method.configs for arg in ("--config", config)],
        f"--seed_everything={seed}",
        *budget_arguments(s.max_epochs, task_steps(task, s), s.checkpoint_every,
                          run_dir / "checkpoints"),
        f"--trainer.accelerator={s.accelerator}",
        f"--trainer.logger.init_args.save_dir={run_dir.parent.parent}",
        f"--trainer.logger.init_args.name={run_dir.parent.name}",
        f"--trainer.logger.init_args.version={run_dir.name}",
        f"--data.init_args.train={task.dataset.store('train')}",
        f"--data.init_args.val={task.dataset.store('val')}",
        f"--data.init_args.num_workers={s.num_workers}",
        f"--data.init_args.label={method.label}",
        *_cli(overrides),
    ]


def task_steps(task: Task, s: Settings) -> int | None:
    """A fit's step budget on ``task``: the scale's ``max_steps`` times the task's
    ``step_budget`` (None: the scale budgets epochs, and so does the task)."""
    return None if s.max_steps is None else round(s.max_steps * task.step_budget)


def budget_arguments(max_epochs: int, max_steps: int | None, checkpoint_every: int,
                     checkpoints: Path) -> list[str]:
    """The trainer's budget, ``max_epochs`` or a step budget, and its checkpoints in
    ``checkpoints``: ``last.ckpt`` after every epoch, or every ``checkpoint_every`` steps
    with a step budget, for a stopped fit to go on from (:func:`steps.fit`)."""
    budget = ([f"--trainer.max_steps={max_steps}", "--trainer.max_epochs=-1"] if max_steps
              else [f"--trainer.max_epochs={max_epochs}"])
    return [*budget, resume_checkpoints(checkpoints, checkpoint_every if max_steps else None)]


def resume_checkpoints(checkpoints: Path, every_n_train_steps: int | None) -> str:
    """The ``--trainer.callbacks`` argument of a fit that can go on where it stopped: its
    ``last.ckpt`` in ``checkpoints``, every epoch or every ``every_n_train_steps`` steps."""
    every = {"every_n_train_steps": every_n_train_steps} if every_n_train_steps else {}
    checkpoint = {"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"dirpath": str(checkpoints), "save_last": True, **every}}
    return f"--trainer.callbacks={json.dumps([checkpoint])}"


def _pretrain_dir(task: Task, s: Settings) -> Path:
    return s.out / _dir(task.dataset) / "pretrain"


def pretrained_checkpoint(task: Task, s: Settings) -> Path:
    """Where the task's pretrained representation ends up (:func:`steps.fit`'s final.ckpt)."""
    return _pretrain_dir(task, s) / "checkpoints" / "final.ckpt"


def pretrain_arguments(task: Task, s: Settings) -> list[str]:
    """``arp fit`` arguments of the task's representation: its config(s), their own budget
    (a scale's ``max_steps`` is the policies'), seed 0, on the dataset's train / val stores
    (``data.init_args.train`` / ``val``), step checkpoints to go on from."""
    run = _pretrain_dir(task, s)
    return [
        "fit", *[arg for config in task.pretrain.configs for arg in ("--config", config)],
        "--seed_everything=0",
        resume_checkpoints(run / "checkpoints", s.checkpoint_every),
        f"--trainer.accelerator={s.accelerator}",
        f"--trainer.default_root_dir={run}",
        f"--trainer.logger.init_args.save_dir={run.parent}",
        f"--trainer.logger.init_args.name={run.name}",
        "--trainer.logger.init_args.version=tensorboard",
        f"--data.init_args.train={task.dataset.store('train')}",
        f"--data.init_args.val={task.dataset.store('val')}",
    ]


def _pretrain_job(task: Task, s: Settings, collects: list[Job], after: list[Job]) -> Job:
    """The dataset's representation, pretrained once for all its fits (every method and
    seed of the tasks on it), ``after`` the labels that write its stores; a stopped attempt
    goes on from its last step checkpoint."""
    run = _pretrain_dir(task, s)
    args = pretrain_arguments(task, s)
    return Job(
        name=f"pretrain {_dir(task.dataset)} representation", marker=run / "fit.marker.json",
        log=run / "fit.log", fresh=run, resume=True,
        settings=[[file_digest(c) for c in task.pretrain.configs], args,
                  steps.VERSIONS["pretrain"]],
        fn=steps.fit, deps=collects, after=after,
        args=lambda _: (args, str(run / "checkpoints")))


def _fit_job(task: Task, method: Method, seed: int, run_dir: Path, s: Settings,
             labelled: list[Job]) -> Job:
    """The fit of ``method`` on the task's dataset with ``seed``, on the label jobs' stores
    (the method's label first); a stopped attempt with the same key goes on where it was."""
    static = fit_arguments(task, method, seed, run_dir, s, None)
    return Job(
        name=f"fit {method.name} seed {seed} on {_dir(task.dataset)}",
        marker=run_dir / "fit.marker.json", log=run_dir / "fit.log", fresh=run_dir, resume=True,
        settings=[[file_digest(c) for c in method.configs], static, s.encoder_fingerprint,
                  steps.VERSIONS["fit"]],
        fn=steps.fit, deps=labelled,
        args=lambda results: (fit_arguments(task, method, seed, run_dir, s,
                                             results[0]["instruction"]),
                              str(run_dir / "checkpoints")))


def _scored(task: Task, method: Method, seed: int) -> str:
    return f"{method.name} seed {seed} on {task.name}"


def _evaluate_job(task: Task, method: Method, seed: int, run_dir: Path, s: Settings,
                  fit_job: Job) -> Job:
    """Scores on the task's envs; online rewards and text conditioning use each env's own
    instruction (a new one on CoinRun-bluegem and Maze III, section 4.3)."""
    folder = run_dir / task.slug
    kwargs = dict(envs=task.envs, episodes=s.eval_episodes, batch_size=s.eval_batch_size,
                  seed=seed, expert=task.dataset.expert, cache_dir=s.cache_dir,
                  env_kwargs=s.eval_env_kwargs, env_instruction=True,
                  hparams={"method": method.name, "task": task.name, "seed": seed,
                           "dataset": _dir(task.dataset), "label": method.label},
                  **_quantile(task))
    name = f"evaluate {_scored(task, method, seed)}"
    return Job(
        name=name, marker=folder / "evaluate.marker.json",
        log=folder / "evaluate.log", settings=[kwargs, steps.VERSIONS["evaluate"]],
        fn=_evaluate_call, deps=[fit_job], summary=steps.evaluation_summary,
        record=s.ledger.evaluation(task, method, seed, name),
        args=lambda results: (str(folder / "evaluation.json"), results[0]["ckpt"], kwargs,
                              s.accelerator))


def _quantile(task: Task) -> dict[str, float]:
    """The task's target-return quantile for evaluation and cycle-consistency; nothing where
    it keeps the evaluation's default (so those jobs' settings, and caches, stay as they
    were)."""
    return {} if task.quantile is None else {"quantile": task.quantile}


def device(accelerator: str) -> str:
    """Where evaluation runs: the GPU when the trainer's accelerator may use one and the
    machine the job runs on (a cluster's node, not the one that planned it) has one."""
    import torch

    gpu = accelerator in ("auto", "gpu", "cuda") and torch.cuda.is_available()
    return "cuda" if gpu else "cpu"


def _evaluate_call(out: str, ckpt: str, kwargs: dict[str, Any],
                   accelerator: str) -> dict[str, Any]:
    return steps.evaluate(out, ckpt=ckpt, device=device(accelerator), **kwargs)


def _cycle_call(out: str, ckpt: str, kwargs: dict[str, Any], accelerator: str) -> dict[str, Any]:
    return steps.cycle(out, ckpt=ckpt, device=device(accelerator), **kwargs)


def _cycle_job(task: Task, method: Method, seed: int, run_dir: Path, s: Settings,
               fit_job: Job) -> Job:
    folder = run_dir / task.slug
    kwargs = dict(env=task.envs["test"], seed=seed, expert=task.dataset.expert,
                  batch_size=s.eval_batch_size, cache_dir=s.cache_dir,
                  env_kwargs=s.eval_env_kwargs, env_instruction=True, **_quantile(task),
                  **(s.cycle or {}))
    name = f"cycle-consistency {_scored(task, method, seed)}"
    return Job(
        name=name, marker=folder / "cycle.marker.json", log=folder / "cycle.log",
        settings=[kwargs, steps.VERSIONS["cycle"]], fn=_cycle_call, deps=[fit_job],
        record=s.ledger.cycle(task, method, seed, name),
        args=lambda results: (str(folder / "cycle_consistency.json"), results[0]["ckpt"],
                              kwargs, s.accelerator))


def _reward_map_job(task: Task, lb: Label, s: Settings, encoder: dict[str, Any],
                    tuning: Job | None) -> Job:
    out = s.out / "reward_maps" / task.slug / lb.name
    kwargs = dict(envs=list(dict.fromkeys(task.envs.values())), levels=s.reward_map_levels,
                  reward=lb.options.get("reward"), instruction=lb.options.get("instruction"),
                  expert=task.dataset.expert, env_kwargs=task.dataset.env_kwargs,
                  plot_levels=min(s.reward_map_levels, 6))

    def args(results: list[dict[str, Any]]) -> tuple:
        spec = {"name": "adapter", "checkpoint": results[0]["ckpt"]} if tuning else encoder
        return (str(out), spec, kwargs)

    name = f"reward map {task.name} {lb.name}"
    return Job(
        name=name, marker=out / "reward_map.marker.json",
        settings=[kwargs, encoder, s.encoder_fingerprint, steps.VERSIONS["reward_map"]],
        fn=_reward_map_call, deps=[tuning] if tuning else [], args=args,
        record=s.ledger.reward_map(task, lb.name, name))


def _reward_map_call(out_dir: str, encoder: dict[str, Any],
                     kwargs: dict[str, Any]) -> dict[str, Any]:
    return steps.reward_map(out_dir, encoder=encoder, **kwargs)
