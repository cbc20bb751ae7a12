"""Hyperparameter groups: the small frozen dataclasses a LightningModule takes one argument
each of (the transformer's shape, the optimization, the return head, ...), so that its
``__init__`` reads like the paper's hyperparameter tables and a config nests them
(``model.init_args.optim.lr``).

LightningCLI stores a module's hyperparameters as the config's plain mapping; a module built
in Python stores the same (:func:`save_plain_hyperparameters`), so that its checkpoints load
with ``torch.load(..., weights_only=True)``. ``load_from_checkpoint`` of such a checkpoint
hands the mappings back to ``__init__``, which reads each with :func:`as_group`.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import asdict, is_dataclass
from typing import Any, TypeVar

import lightning.pytorch as pl

Group = TypeVar("Group")


def as_group(kind: type[Group], value: Group | Mapping[str, Any]) -> Group:
    """``value`` as a ``kind`` group: itself, or the group its mapping of fields describes."""
    return value if isinstance(value, kind) else kind(**value)


def save_plain_hyperparameters(module: pl.LightningModule) -> None:
    """``module.save_hyperparameters()`` from the caller's ``__init__``, with every group
    stored as the plain mapping of its fields."""
    frame = inspect.currentframe().f_back
    module.save_hyperparameters(frame=frame)
    if any(is_dataclass(value) for value in module.hparams.values()):
        module.save_hyperparameters(
            {key: asdict(value) if is_dataclass(value) else value
             for key, value in module.hparams.items()}, frame=frame)
