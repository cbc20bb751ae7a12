"""The LightningCLI behind ``arp fit | validate | test``.

On top of Lightning's: a bad option, value, config file or checkpoint is one line
(:mod:`arp_lightning.errors`); ``--ckpt_path last`` finds the run's ``last.ckpt`` and a
resumed fit logs to the logger version it was saved from (:class:`LoggerVersion` records
it in every checkpoint); the stores are opened and locked before the trainer writes
anything; a distributed run's process group is destroyed before its processes exit
(:class:`ReleaseProcessGroup`); and Lightning's advertising tips and deprecation noise stay
out of the logs.

What a model must agree on with its data is written once, under ``data``, and linked into
the model (:meth:`ArpLightningCLI.add_arguments_to_parser`): the windows' ``context_length``
and ``frame_stack``, whether they hold the goal frame (``goal``, the model's
``goal_conditioned``), the cameras (``views``), and, read from the training store when the
classes are built, its action space (the model's ``num_actions``, ``action_dim`` and
``action_type``).
"""

from __future__ import annotations

import atexit
import glob
import logging
import os
import warnings
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import numpy as np
import torch.distributed
import yaml
from gymnasium import spaces
from jsonargparse import ArgumentError, Namespace
from lightning.fabric.utilities.exceptions import MisconfigurationException
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI

from arp_lightning.errors import (
    ConfigError,
    check_yaml_files,
    config_files,
    describe_parser_error,
    read_checkpoint,
)
from arp_lightning.registry import PARSER_MODE

LOGGER_VERSION_KEY = "arp_logger_version"
SUBCOMMANDS = ("fit", "validate", "test")
NOISE_PREFIXES = ("💡 Tip:", "TPU available: False", "HPU available: False")


def discrete_actions(space: spaces.Space) -> int | None:
    """ARP-DT's ``num_actions``: the size of a Discrete space (None for any other)."""
    return int(space.n) if isinstance(space, spaces.Discrete) else None


def action_dim(space: spaces.Space) -> int:
    """The number of discrete actions, or the size of a continuous action vector."""
    return int(space.n) if isinstance(space, spaces.Discrete) else int(np.prod(space.shape))


def action_type(space: spaces.Space) -> str:
    return "discrete" if isinstance(space, spaces.Discrete) else "continuous"


# model.init_args.<target> <- data.init_args.<source>, when the arguments are parsed
PARSED_LINKS = {"context_length": "context_length", "frame_stack": "frame_stack",
                "goal_conditioned": "goal", "views": "views"}
# model.init_args.<target> <- a function of the data's training store's action space, when
# the DataModule is built
ACTION_LINKS = {"num_actions": discrete_actions, "action_dim": action_dim,
                "action_type": action_type}


class LoggerVersion(pl.Callback):
    """Records the logger's version in every checkpoint, so that resuming from it
    continues the same run folder and curves."""

    def on_save_checkpoint(self, trainer: pl.Trainer, pl_module: pl.LightningModule,
                           checkpoint: dict[str, Any]) -> None:
        if trainer.logger is not None:
            checkpoint[LOGGER_VERSION_KEY] = trainer.logger.version


def destroy_process_group() -> None:
    """Destroy the default process group, if there is one."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()


class ReleaseProcessGroup(pl.Callback):
    """Destroys the process group when each process of a distributed run exits.

    Lightning arranges this for NCCL only. A gloo group (DDP on CPUs) left to the
    interpreter's own teardown can abort the process as it exits ("terminate called without
    an active exception", seen once in CI on ``tests/test_ddp.py``). Registered with
    ``atexit``, not done in ``teardown``, so that a later ``trainer.test`` in the same
    process still finds the group."""

    def setup(self, trainer: pl.Trainer, pl_module: pl.LightningModule, stage: str) -> None:
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            atexit.unregister(destroy_process_group)  # once, however many fits
            atexit.register(destroy_process_group)


class _DropNoise(logging.Filter):
    """Drops Lightning's advertising tips and the 'no TPU / HPU' lines."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(NOISE_PREFIXES)


def quiet_lightning_logs() -> None:
    """Keep the fit logs to what the user needs (idempotent)."""
    logger = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    if not any(isinstance(f, _DropNoise) for f in logger.filters):
        logger.addFilter(_DropNoise())
    warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\).*")


class ArpLightningCLI(LightningCLI):
    """LightningCLI in omegaconf mode (``${...}`` interpolation, several ``--config`` files
    composed in order) with one-line errors and resumable runs."""

    def __init__(self, args: list[str], parser_mode: str = PARSER_MODE) -> None:
        quiet_lightning_logs()
        strict = {"exit_on_error": False}
        try:
            super().__init__(
                subclass_mode_model=True,
                subclass_mode_data=True,
                parser_kwargs={"parser_mode": parser_mode, **strict,
                               **{c: dict(strict) for c in SUBCOMMANDS}},
                save_config_kwargs={"overwrite": True},
                auto_configure_optimizers=False,
                trainer_defaults={"callbacks": [LoggerVersion(), ReleaseProcessGroup()]},
                args=args,
            )
        except (MisconfigurationException, ValueError) as exc:
            self._close_stores()
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(describe_parser_error(str(exc))) from exc

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        """Link what the model takes from its data (see the module's docstring); a model
        or DataModule without the argument is left out of its link."""
        for target, source in PARSED_LINKS.items():
            parser.link_arguments(f"data.init_args.{source}", f"model.init_args.{target}")
        for target, compute in ACTION_LINKS.items():
            parser.link_arguments("data.action_space", f"model.init_args.{target}",
                                  compute_fn=compute, apply_on="instantiate")

    def parse_arguments(self, parser: Any, args: Any) -> None:
        """Parse ``args`` (a list, as given to ``arp``); errors become one line."""
        check_yaml_files(args)
        check_no_linked_model_arguments(args)
        try:
            self.config = parser.parse_args(args)
        except ArgumentError as exc:
            raise ConfigError(describe_parser_error(str(exc), self._options(args))) from exc
        self._resolve_ckpt_path()

    def _options(self, args: list[str]) -> list[str]:
        """The option strings of the subcommand in ``args`` (for close-match suggestions)."""
        parsers = getattr(self, "_subcommand_parsers", {})
        parser = parsers.get(args[0], self.parser) if args else self.parser
        return [s for action in parser._actions for s in action.option_strings
                if s.startswith("--")]

    def _resolve_ckpt_path(self) -> None:
        """Check the checkpoint is readable (``last``: the run's newest ``last*.ckpt``); a fit
        resumed from it keeps its logger version."""
        self._resumed_from = None
        subcommand = self.config.get("subcommand")
        cfg = self.config.get(subcommand) if subcommand else None
        if cfg is None or not cfg.get("ckpt_path"):
            return
        path = last_checkpoint(cfg.trainer) if cfg.ckpt_path == "last" else Path(cfg.ckpt_path)
        checkpoint = read_checkpoint(path, "ckpt_path")
        self._resumed_from = path
        warnings.filterwarnings("ignore", message=r"Checkpoint directory .* is not empty")
        version = checkpoint.get(LOGGER_VERSION_KEY)
        logger = cfg.trainer.get("logger")
        if subcommand == "fit" and version is not None and isinstance(logger, Namespace):
            if logger.get("init_args") is not None and logger.init_args.get("version") is None:
                logger.init_args.version = version

    def before_instantiate_classes(self) -> None:
        """``ckpt_path: last`` becomes the file found (after Lightning has read the model
        settings of an explicit checkpoint file, which ``last`` does not override). The
        settings Lightning read from a checkpoint file hold the values the links gave the
        model (the action space's, also those its class does not take, e.g. ARP-DT's
        ``action_dim``): they are left to the links, which give them again."""
        if self._resumed_from is None:
            return
        cfg = self.config[self.config.subcommand]
        cfg.ckpt_path = str(self._resumed_from)
        model = cfg.get("model")
        extra = model.get("dict_kwargs") if isinstance(model, Namespace) else None
        for key in (*ACTION_LINKS, *PARSED_LINKS) if extra else ():
            extra.pop(key, None)

    def instantiate_trainer(self, **kwargs: Any) -> pl.Trainer:
        """Open and lock the DataModule's stores first (``open_stores``), so a missing or
        busy store stops the command before the trainer logs or writes anything."""
        if self._owns_stores():
            self.datamodule.open_stores()
        return super().instantiate_trainer(**kwargs)

    def _owns_stores(self) -> bool:
        return callable(getattr(getattr(self, "datamodule", None), "open_stores", None))

    def _close_stores(self) -> None:
        """Release the stores' locks after a failure (teardown may not have run)."""
        if self._owns_stores():
            self.datamodule.teardown(None)


def check_no_linked_model_arguments(args: list[str]) -> None:
    """A value the model takes from its data, given under ``model`` (in a ``--config`` file
    or on the command line), is one clear error: the link would replace it unseen."""
    given = [(arg[2:].split("=", 1)[0], "the command line") for arg in args
             if arg.startswith("--model.init_args.")]
    for path in config_files(args):
        model = (yaml.safe_load(path.read_text()) or {}).get("model")
        init_args = model.get("init_args") if isinstance(model, dict) else None
        given += [(f"model.init_args.{key}", str(path)) for key in init_args or {}]
    for key, where in given:
        target = key.removeprefix("model.init_args.")
        if target in PARSED_LINKS:
            raise ConfigError(f"{key} ({where}): the model takes it from "
                              f"data.init_args.{PARSED_LINKS[target]}; set it there")
        if target in ACTION_LINKS:
            raise ConfigError(f"{key} ({where}): the model takes it from the action space of "
                              "the data's training store; leave it out")


def checkpoint_folders(trainer: Namespace) -> list[str]:
    """Where the trainer config's ModelCheckpoints write, as glob patterns: their
    ``dirpath``, or else the ``checkpoints`` folder of every logger version (Lightning's
    default place)."""
    callbacks = trainer.get("callbacks") or []
    explicit = [str(cb.init_args.dirpath) for cb in callbacks
                if isinstance(cb, Namespace) and str(cb.get("class_path", "")).endswith(
                    "ModelCheckpoint") and cb.get("init_args") and cb.init_args.get("dirpath")]
    if explicit:
        return explicit
    root = Path(trainer.get("default_root_dir") or os.getcwd())
    logger = trainer.get("logger")
    if isinstance(logger, list):
        logger = logger[0] if logger else False
    if logger is False:
        return [str(root / "checkpoints")]
    args = (logger.get("init_args") if isinstance(logger, Namespace) else None) or Namespace()
    folder = Path(args.get("save_dir") or root) / (args.get("name", "lightning_logs") or "")
    return [str(folder / "*" / "checkpoints")]


def last_checkpoint(trainer: Namespace) -> Path:
    """The newest ``last*.ckpt`` (written by ``save_last: true``) where the fit checkpoints."""
    folders = checkpoint_folders(trainer)
    found = [Path(p) for folder in folders for p in glob.glob(str(Path(folder) / "last*.ckpt"))]
    if not found:
        raise ConfigError(f"ckpt_path: last: no last.ckpt in {', '.join(folders)} (nothing to "
                          "resume; checkpoints need save_last: true)")
    return max(found, key=lambda p: p.stat().st_mtime)
