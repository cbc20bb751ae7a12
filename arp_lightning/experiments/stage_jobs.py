"""One :class:`~arp_lightning.pipeline.Job` per stage run of an experiment: what it runs
(:mod:`.steps`), where it writes, what its key covers (its settings: the configs' digests,
the mini-CLIP weights' fingerprint, the stage's version in ``steps.VERSIONS``) and, for
evaluations, cycle-consistency, return sensitivity and reward maps, its record in the
ledger.

Layout: stores in ``<data>/<dataset>/<split>.h5``; per dataset ``<runs>/<dataset>/`` holds
the label reports, the fine-tuned adapters (``finetune_<label>/``), a pretrained
representation (``pretrain/``, where the task has one) and one TensorBoard run per method and
seed (``<method>/seed_<n>/``), inside which every task scored with that agent has its folder
(``<task>/evaluation.json``, ``cycle_consistency.json``, TensorBoard events). Reward maps go
to ``<runs>/reward_maps/<task>/<label>/``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arp_lightning.experiments import steps
from arp_lightning.experiments.arguments import (
    fit_arguments,
    key_arguments,
    override_arguments,
    pretrain_arguments,
    pretrain_dir,
    with_mini_clip,
)
from arp_lightning.experiments.config import ExperimentConfig
from arp_lightning.experiments.ledger import Ledger
from arp_lightning.experiments.spec import Dataset, Label, Method, Task
from arp_lightning.fingerprint import file_digest
from arp_lightning.pipeline import Job
from arp_lightning.registry import EXPERTS
from arp_lightning.stages.collect import expert_record

MINI_CLIP = {"name": "mini_clip"}


@dataclass(frozen=True)
class Context:
    """What every job of one experiment reads: its config, the fingerprint of the mini-CLIP
    weights its stages use and the jobs its launcher runs at once."""

    config: ExperimentConfig
    encoder_fingerprint: str
    slots: int

    @classmethod
    def of(cls, config: ExperimentConfig, slots: int) -> Context:
        from arp_lightning.encoder import build_encoder

        encoder = with_mini_clip(MINI_CLIP, config.mini_clip_checkpoint)
        return cls(config, build_encoder(encoder).fingerprint, slots)

    @property
    def encoder(self) -> dict[str, Any]:
        """The frozen encoder's spec: mini-CLIP with the experiment's weights."""
        return with_mini_clip(MINI_CLIP, self.config.mini_clip_checkpoint)

    @property
    def runs(self) -> Path:
        return self.config.run_folder

    @property
    def ledger(self) -> Ledger:
        return Ledger(self.config.ledger_folder)


def _markers(dataset: Dataset) -> Path:
    return dataset.dir / "markers"


def collect_job(dataset: Dataset, split: str) -> Job:
    """One split's expert demonstrations."""
    settings = dict(dataset.splits[split])
    cap = {} if dataset.max_length is None else {"max_length": dataset.max_length}
    stored = {**expert_record(EXPERTS.build(dataset.expert)),
              "keep_failures": dataset.keep_failures, **cap}  # no cap: the keys as before
    return Job(
        name=f"collect {dataset.slug}/{split}", marker=_markers(dataset) / f"collect_{split}.json",
        settings=[dataset.env, dataset.expert, dataset.env_kwargs, split, settings,
                  steps.VERSIONS["collect"], stored],
        fn=steps.collect_split,
        args=lambda _: (str(dataset.dir), dataset.env, dataset.expert, dataset.env_kwargs, split,
                        settings, dataset.keep_failures, dataset.max_length))


def label_job(dataset: Dataset, lb: Label, ctx: Context, collects: list[Job], after: list[Job],
              options: dict[str, Any]) -> Job:
    """Rewards and returns of label ``lb`` with the frozen encoder, and the ``arp label``
    ``options`` (the feature caches the base label writes)."""
    report = ctx.runs / dataset.slug / f"label_{lb.name}"
    encoder = ctx.encoder
    return Job(
        name=f"label {dataset.slug} {lb.name}", marker=_markers(dataset) / f"label_{lb.name}.json",
        settings=[lb.name, options, encoder, ctx.encoder_fingerprint, str(report),
                  steps.VERSIONS["label"]],
        fn=steps.label_stores, deps=collects, after=after,
        args=lambda _: (dataset.stores, lb.name, encoder, options, str(report)))


def finetune_job(task: Task, lb: Label, ctx: Context, collects: list[Job]) -> Job:
    """CLIP-Adapters for label ``lb``: the task's fine-tuning config with the label's
    overrides (an ablation: ``model.init_args.beta: 0``; from random weights: ``encoder``)."""
    dataset, config = task.dataset, ctx.config
    run = ctx.runs / dataset.slug / f"finetune_{lb.name}"
    overrides = {"trainer.max_epochs": config.finetune_epochs,
                 "trainer.accelerator": config.accelerator}
    if config.mini_clip_checkpoint is not None:
        overrides["model.init_args.encoder"] = ctx.encoder

    def args(results: list[dict[str, Any]]) -> tuple:
        instruction = {"model.init_args.instruction": results[0]["instruction"]}
        return (task.finetune, str(run), dataset.store("train"), dataset.store("val"),
                override_arguments({**overrides, **instruction, **(lb.finetune or {})}))

    return Job(
        name=f"fine-tune {dataset.slug} {lb.name}", marker=run.parent / f"finetune_{lb.name}.json",
        settings=[file_digest(task.finetune), overrides, lb.finetune, ctx.encoder_fingerprint,
                  steps.VERSIONS["finetune"]],
        fn=steps.finetune, deps=collects, fresh=run,
        log=run.parent / f"finetune_{lb.name}.log", args=args)


def relabel_job(dataset: Dataset, lb: Label, ctx: Context, collects: list[Job], tuning: Job,
                after: list[Job]) -> Job:
    """Rewards and returns of label ``lb`` with its fine-tuned CLIP-Adapters (``tuning``)."""
    report = ctx.runs / dataset.slug / f"label_{lb.name}"
    return Job(
        name=f"label {dataset.slug} {lb.name}", marker=_markers(dataset) / f"label_{lb.name}.json",
        settings=[lb.name, lb.options, str(report), steps.VERSIONS["label"]],
        fn=steps.label_stores,
        deps=[*collects, tuning], after=after,
        args=lambda results: (dataset.stores, lb.name,
                              {"name": "adapter", "checkpoint": results[-1]["ckpt"]},
                              lb.options, str(report)))


def pretrain_job(task: Task, ctx: Context, collects: list[Job], after: list[Job]) -> Job:
    """The dataset's representation, pretrained once for all its fits (every method and
    seed of the tasks on it), ``after`` the labels that write its stores; a stopped attempt
    goes on from its last step checkpoint."""
    run = pretrain_dir(task, ctx.config)
    args = pretrain_arguments(task, ctx.config)
    return Job(
        name=f"pretrain {task.dataset.slug} representation", marker=run / "fit.marker.json",
        log=run / "fit.log", fresh=run, resume=True,
        settings=[key_arguments(args), steps.VERSIONS["pretrain"]],
        fn=steps.fit, deps=collects, after=after,
        args=lambda _: (args, str(run / "checkpoints")))


def fit_job(task: Task, method: Method, seed: int, run_dir: Path, ctx: Context,
            labelled: list[Job]) -> Job:
    """The fit of ``method`` on the task's dataset with ``seed``, on the label jobs' stores
    (the method's label first); a stopped attempt with the same key goes on where it was."""
    static = fit_arguments(task, method, seed, run_dir, ctx.config, None)
    return Job(
        name=f"fit {method.name} seed {seed} on {task.dataset.slug}",
        marker=run_dir / "fit.marker.json", log=run_dir / "fit.log", fresh=run_dir, resume=True,
        settings=[key_arguments(static), ctx.encoder_fingerprint, steps.VERSIONS["fit"]],
        fn=steps.fit, deps=labelled,
        args=lambda results: (fit_arguments(task, method, seed, run_dir, ctx.config,
                                             results[0]["instruction"]),
                              str(run_dir / "checkpoints")))


def _scored(task: Task, method: Method, seed: int) -> str:
    return f"{method.name} seed {seed} on {task.name}"


def evaluation_settings(task: Task, method: Method, seed: int, ctx: Context) -> dict[str, Any]:
    """``arp evaluate``'s flat options for the agent on the task, but for its envs: online
    rewards and text conditioning use each env's own instruction (a new one on
    CoinRun-bluegem and Maze III, section 4.3). With the experiment's ``return_sweep``, a
    return-conditioned method is also scored against the target return R_0 (section 3.2);
    without one the job's key is as before."""
    config = ctx.config
    settings = dict(episodes=config.eval_episodes, batch_size=config.eval_batch_size, seed=seed,
                    expert=task.scoring_expert, cache_dir=config.cache_dir,
                    env_kwargs=config.eval_env_kwargs, env_instruction=True,
                    hparams={"method": method.name, "task": task.name, "seed": seed,
                             "dataset": task.dataset.slug, "label": method.label},
                    quantile=task.quantile)
    if config.return_sweep is not None and method.reads_return:
        settings["return_quantiles"] = list(config.return_sweep)
    return settings


def evaluate_job(task: Task, method: Method, seed: int, run_dir: Path, ctx: Context,
                 fit: Job, envs: dict[str, str]) -> Job:
    """Scores on ``envs``: the task's envs that no earlier task scores with the same agent
    and :func:`evaluation_settings` (CoinRun-bluegem's training env is CoinRun's)."""
    config, folder = ctx.config, run_dir / task.slug
    kwargs = {"envs": envs, **evaluation_settings(task, method, seed, ctx)}
    name = f"evaluate {_scored(task, method, seed)}"
    if envs != task.envs:
        name += f" ({', '.join(envs)})"
    return Job(
        name=name, marker=folder / "evaluate.marker.json",
        log=folder / "evaluate.log", settings=[kwargs, steps.VERSIONS["evaluate"]],
        fn=_evaluate_call, deps=[fit], summary=steps.evaluation_summary,
        record=ctx.ledger.evaluation(task, method, seed, name),
        args=lambda results: (str(folder / "evaluation.json"), results[0]["ckpt"], kwargs,
                              config.accelerator))


def cycle_job(task: Task, method: Method, seed: int, run_dir: Path, ctx: Context,
              fit: Job) -> Job:
    """Cycle-consistency of the agent's hidden states on the task's test env (section 4.5)."""
    config, folder = ctx.config, run_dir / task.slug
    kwargs = dict(env=task.envs["test"], seed=seed, expert=task.scoring_expert,
                  batch_size=config.eval_batch_size, cache_dir=config.cache_dir,
                  env_kwargs=config.eval_env_kwargs, env_instruction=True, quantile=task.quantile,
                  **(config.cycle or {}))
    name = f"cycle-consistency {_scored(task, method, seed)}"
    return Job(
        name=name, marker=folder / "cycle.marker.json", log=folder / "cycle.log",
        settings=[kwargs, steps.VERSIONS["cycle"]], fn=_cycle_call, deps=[fit],
        record=ctx.ledger.cycle(task, method, seed, name),
        args=lambda results: (str(folder / "cycle_consistency.json"), results[0]["ckpt"],
                              kwargs, config.accelerator))


def sensitivity_job(task: Task, method: Method, seed: int, run_dir: Path, ctx: Context,
                    fit: Job) -> Job:
    """How far the agent's action moves with its return-to-go on its validation windows
    (section 3.2), once per agent, whichever tasks score it."""
    config, dataset = ctx.config, task.dataset.slug
    kwargs = dict(windows=config.return_sensitivity, seed=0)
    name = f"return sensitivity {method.name} seed {seed} on {dataset}"
    return Job(
        name=name, marker=run_dir / "return_sensitivity.marker.json",
        log=run_dir / "return_sensitivity.log",
        settings=[kwargs, steps.VERSIONS["return_sensitivity"]], fn=_sensitivity_call,
        deps=[fit], record=ctx.ledger.return_sensitivity(dataset, method, seed, name),
        args=lambda results: (str(run_dir / "return_sensitivity.json"), results[0]["ckpt"],
                              kwargs, config.accelerator))


def reward_map_job(task: Task, lb: Label, ctx: Context, tuning: Job | None,
                   envs: dict[str, str]) -> Job:
    """Label ``lb``'s reward along the expert's episodes on ``envs``, the task's envs that no
    earlier task maps (CoinRun-bluegem's training env is CoinRun's), with the frozen encoder
    or the label's fine-tuned CLIP-Adapters (``tuning``)."""
    out = ctx.runs / "reward_maps" / task.slug / lb.name
    levels, encoder = ctx.config.reward_map_levels, ctx.encoder
    kwargs = dict(envs=list(dict.fromkeys(envs.values())), levels=levels,
                  reward=lb.options.get("reward"), instruction=lb.options.get("instruction"),
                  expert=task.scoring_expert, env_kwargs=task.dataset.env_kwargs,
                  plot_levels=min(levels, 6))

    def args(results: list[dict[str, Any]]) -> tuple:
        spec = {"name": "adapter", "checkpoint": results[0]["ckpt"]} if tuning else encoder
        return (str(out), spec, kwargs)

    name = f"reward map {task.name} {lb.name}"
    if envs != task.envs:
        name += f" ({', '.join(envs)})"
    return Job(
        name=name, marker=out / "reward_map.marker.json",
        settings=[kwargs, encoder, ctx.encoder_fingerprint, steps.VERSIONS["reward_map"]],
        fn=_reward_map_call, deps=[tuning] if tuning else [], args=args,
        record=ctx.ledger.reward_map(task, lb.name, name))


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


def _sensitivity_call(out: str, ckpt: str, kwargs: dict[str, Any],
                      accelerator: str) -> dict[str, Any]:
    return steps.return_sensitivity(out, ckpt=ckpt, device=device(accelerator), **kwargs)


def _reward_map_call(out_dir: str, encoder: dict[str, Any],
                     kwargs: dict[str, Any]) -> dict[str, Any]:
    return steps.reward_map(out_dir, encoder=encoder, **kwargs)
