"""The frames of every camera at each step, for the multi-view masked autoencoder (MV-MWM,
Seo et al. 2023, section 3.1; :mod:`arp_lightning.models.mvmae`).

A sample is one step of one episode seen by ``views``: ``front`` is the store's
observation (``frames``), any other name an extra view recorded beside it
(``views/<name>/frames``, :mod:`arp_lightning.views`), so the pretraining reads the front
and wrist cameras of the same demonstrations the world model then learns from.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from arp_lightning.data.datamodule import StoreDataModule
from arp_lightning.store import StoreError, TrajectoryStore
from arp_lightning.store.codecs import view_keys
from arp_lightning.views import FRONT_VIEW


class MultiViewFrames(Dataset):
    """Every step of one store as ``{"frames": uint8 [V, H, W, 3]}``, the views in order."""

    def __init__(self, path: str | Path, views: Sequence[str]) -> None:
        self.store = TrajectoryStore(path)
        if not views or views[0] != FRONT_VIEW:
            raise StoreError(f"data.views must start with '{FRONT_VIEW}', got {list(views)}")
        missing = [name for name in views[1:] if name not in self.store.views]
        if missing:
            raise StoreError(f"{self.store.path}: no view '{missing[0]}' (views: "
                             f"{list(self.store.views)}; collect with the camera, e.g. "
                             "configs/tasks/pickup_cup/data_recovery.yaml)")
        self.keys = ("frames", *(view_keys(name)[0] for name in views[1:]))

    def __len__(self) -> int:
        return self.store.num_steps

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        return {key: value[0] for key, value in self.__getitems__([index]).items()}

    def __getitems__(self, indices: list[int]) -> dict[str, torch.Tensor]:
        """A whole batch: one read per step and view."""
        index = np.asarray(indices, np.int64)
        episodes, steps = self.store.episode_of_step[index], self.store.step_in_episode[index]
        reads = [self.store.window(int(e), int(t), 1, self.keys)
                 for e, t in zip(episodes, steps, strict=True)]
        frames = np.stack([np.concatenate([read[key] for key in self.keys]) for read in reads])
        return {"frames": torch.from_numpy(frames)}


class MultiViewDataModule(StoreDataModule):
    """Train / val steps of the stores seen by ``views`` (``front`` first, then extra views
    the stores record); see :class:`~arp_lightning.data.datamodule.StoreDataModule`."""

    def __init__(
        self,
        train: str,
        val: str | None = None,
        views: Sequence[str] = (FRONT_VIEW, "wrist"),
        batch_size: int = 64,
        num_workers: int = 0,
    ) -> None:
        super().__init__(train, val)
        self.save_hyperparameters()

    def dataset(self, path: str, train: bool) -> MultiViewFrames:
        return MultiViewFrames(path, self.hparams.views)
