"""The ``arp fit`` argument lists of an experiment's fits and pretrainings (LightningCLI reads
argv): the method's configs, then the runner's settings (seed, budget, checkpoints to go on
from, logger folders, the dataset's stores), then the overrides (the experiment's, the
task's and the method's own)."""

from __future__ import annotations

import json
from itertools import pairwise
from pathlib import Path
from typing import Any

from arp_lightning.experiments.config import ExperimentConfig
from arp_lightning.experiments.spec import Method, Task
from arp_lightning.fingerprint import file_digest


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


def override_arguments(overrides: dict[str, Any]) -> list[str]:
    """``--key=value`` arguments; values other than strings as JSON (which YAML reads)."""
    return [f"--{key}={value if isinstance(value, str) else json.dumps(value)}"
            for key, value in overrides.items()]


def config_arguments(configs: tuple[str, ...]) -> list[str]:
    """``--config <file>`` for each config, composed in order."""
    return [arg for config in configs for arg in ("--config", config)]


def key_arguments(arguments: list[str]) -> list[str]:
    """``arguments`` as a job's key holds them: each ``--config`` file by its content's
    digest, so that a config found elsewhere (moved, or the installed package's copy) keeps
    the key and an edited one changes it."""
    return [file_digest(arg) if before == "--config" else arg
            for before, arg in pairwise(["", *arguments])]


def fit_arguments(task: Task, method: Method, seed: int, run_dir: Path, config: ExperimentConfig,
                  instruction: str | None) -> list[str]:
    """``arp fit`` arguments: the method's config with the task's data, instruction and lambda
    (paper appendix A: 0.01 CoinRun, 0.001 Maze) and its pretrained representation's
    checkpoint, then the method's overrides (the experiment's, the task's and its own); the
    policy's encoders point at the experiment's mini-CLIP."""
    overrides: dict[str, Any] = {}
    if "instruction" in method.model and instruction is not None:
        overrides["model.init_args.instruction"] = instruction
    has_return_head = (method.reads_return
                       and ((method.model.get("return_loss") or {}).get("weight") or 0) > 0)
    if task.return_weight is not None and has_return_head:
        overrides["model.init_args.return_loss.weight"] = task.return_weight
    if task.pretrain is not None:
        overrides[task.pretrain.into] = str(pretrained_checkpoint(task, config))
    overrides.update(method.overrides)
    for key in ("obs_encoder", "text_encoder"):
        spec = overrides.get(f"model.init_args.{key}", method.model.get(key))
        if isinstance(spec, dict):
            overrides[f"model.init_args.{key}"] = with_mini_clip(spec, config.mini_clip_checkpoint)
    return [
        "fit", *config_arguments(method.configs),
        f"--seed_everything={seed}",
        *budget_arguments(config.max_epochs, task_steps(task, config), config.checkpoint_every,
                          run_dir / "checkpoints"),
        f"--trainer.accelerator={config.accelerator}",
        f"--trainer.logger.init_args.save_dir={run_dir.parent.parent}",
        f"--trainer.logger.init_args.name={run_dir.parent.name}",
        f"--trainer.logger.init_args.version={run_dir.name}",
        f"--data.init_args.train={task.dataset.store('train')}",
        f"--data.init_args.val={task.dataset.store('val')}",
        f"--data.init_args.num_workers={config.num_workers}",
        f"--data.init_args.label={method.label}",
        *override_arguments(overrides),
    ]


def task_steps(task: Task, config: ExperimentConfig) -> int | None:
    """A fit's step budget on ``task``: the scale's ``max_steps`` times the task's
    ``step_budget`` (None: the scale budgets epochs, and so does the task)."""
    return None if config.max_steps is None else round(config.max_steps * task.step_budget)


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


def pretrain_dir(task: Task, config: ExperimentConfig) -> Path:
    """Where the task's dataset's representation is pretrained."""
    return config.run_folder / task.dataset.slug / "pretrain"


def pretrained_checkpoint(task: Task, config: ExperimentConfig) -> Path:
    """Where the task's pretrained representation ends up (:func:`steps.fit`'s final.ckpt)."""
    return pretrain_dir(task, config) / "checkpoints" / "final.ckpt"


def pretrain_arguments(task: Task, config: ExperimentConfig) -> list[str]:
    """``arp fit`` arguments of the task's representation: its config(s), their own budget
    (a scale's ``max_steps`` is the policies'), seed 0, on the dataset's train / val stores
    (``data.init_args.train`` / ``val``), step checkpoints to go on from."""
    run = pretrain_dir(task, config)
    return [
        "fit", *config_arguments(task.pretrain.configs),
        "--seed_everything=0",
        resume_checkpoints(run / "checkpoints", config.checkpoint_every),
        f"--trainer.accelerator={config.accelerator}",
        f"--trainer.default_root_dir={run}",
        f"--trainer.logger.init_args.save_dir={run.parent}",
        f"--trainer.logger.init_args.name={run.name}",
        "--trainer.logger.init_args.version=tensorboard",
        f"--data.init_args.train={task.dataset.store('train')}",
        f"--data.init_args.val={task.dataset.store('val')}",
    ]
