"""Transitions for fine-tuning the encoder with VIP + IDM (paper section 3.3, appendix D).

One sample per step t of every episode: the episode's first frame o_1, o_t, o_{t+1} (the
stored final frame after the last action), the action a_t actually taken at t, and the
VIP reward of the transition: 0 into the final frame of a successful episode (the goal),
-1 otherwise.

Two paths: frames read from the store per sample (optionally colour-jittered, the same
draw for all frames of a sample), or, with ``cache_features``, the frozen encoder's
multi-scale features computed once per frame at setup and reused every epoch.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import gymnasium
import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from arp_lightning.data.datamodule import Augmentation, AugmentationDraw, action_space_of
from arp_lightning.data.resumable_shuffle import ResumableShuffle
from arp_lightning.data.worker_streams import WorkerStreams
from arp_lightning.store import StoreLock, TrajectoryStore

if TYPE_CHECKING:
    from arp_lightning.models.adapter_finetuner import AdaptedEncoder

FRAME_KEYS = ("first", "obs", "next")


class TransitionIndex:
    """Where the frames of sample i live: rows of ``frames``, or ``final_frames`` after N."""

    def __init__(self, store: TrajectoryStore) -> None:
        n = store.num_steps
        episode = store.episode_of_step
        last = store.step_in_episode == store.lengths[episode] - 1
        self.episode = episode
        self.first = store.offsets[episode]
        self.obs = np.arange(n)
        # frame rows 0..N-1 are the steps, N + e is the final frame of episode e
        self.next = np.where(last, n + episode, np.arange(n) + 1)
        self.reward = np.where(last & store.success[episode], 0.0, -1.0).astype(np.float32)

    def __len__(self) -> int:
        return len(self.obs)


def read_frame_row(store: TrajectoryStore, row: int) -> np.ndarray:
    """Frame ``row`` in :class:`TransitionIndex` numbering (steps, then final frames)."""
    n = store.num_steps
    return store.final_frame(row - n) if row >= n else store.step_frame(row)


class TransitionDataset(Dataset):
    """VIP/IDM transitions of one store, as frames or as rows of a feature cache."""

    def __init__(
        self,
        store: TrajectoryStore,
        features: torch.Tensor | None = None,
        augment: Augmentation | None = None,
    ) -> None:
        self.store, self.features, self.augment = store, features, augment
        self.index = TransitionIndex(store)
        self.actions = torch.from_numpy(store.read("actions"))
        self.worker_streams = WorkerStreams(self.random_draws)

    def __len__(self) -> int:
        return len(self.index)

    def random_draws(self, n: int, generator: torch.Generator | None) -> list:
        """What a batch of ``n`` samples draws: an augmentation for each (None: nothing)."""
        if self.augment is None:
            return [None] * n
        return [self.augment.draw(generator) for _ in range(n)]

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.__getitems__([i])[0]

    def __getitems__(self, indices: list[int]) -> list[dict[str, torch.Tensor]]:
        """A batch's samples, before the DataLoader collates them."""
        generator = self.worker_streams.generator() if self.augment is not None else None
        draws = self.random_draws(len(indices), generator)
        return [self.sample(i, draw) for i, draw in zip(indices, draws, strict=True)]

    def sample(self, i: int, draw: AugmentationDraw | None) -> dict[str, torch.Tensor]:
        """Sample ``i``, its frames augmented with ``draw`` (cached features never are)."""
        rows = [int(self.index.first[i]), int(self.index.obs[i]), int(self.index.next[i])]
        if self.features is not None:
            frames = self.features[rows]
        else:
            frames = torch.from_numpy(np.stack([read_frame_row(self.store, r) for r in rows]))
            if draw is not None:
                frames = self.augment.apply(frames, draw)
        return {
            **dict(zip(FRAME_KEYS, frames, strict=True)),
            "action": self.actions[i],
            "reward": torch.tensor(self.index.reward[i]),
        }


@torch.no_grad()
def multiscale_feature_cache(store: TrajectoryStore, encoder: AdaptedEncoder, batch_size: int):
    """What the adapted encoder's image adapter reads of its frozen base, [N + E, F]
    (:meth:`~arp_lightning.models.adapter_finetuner.AdaptedEncoder.image_adapter_input`):
    every step's frame, then final frames."""
    chunks = [encoder.image_adapter_input(torch.from_numpy(frames))
              for _, frames in store.iter_frames(batch_size)]
    finals = store.read("final_frames")
    chunks += [encoder.image_adapter_input(torch.from_numpy(finals[a : a + batch_size]))
               for a in range(0, len(finals), batch_size)]
    return torch.cat(chunks).float()


class FinetuneDataModule(ResumableShuffle, pl.LightningDataModule):
    """Train/val transitions for :class:`arp_lightning.models.adapter_finetuner.AdapterFinetuner`.

    Args:
        train_store, val_store: store files (val: held-out episodes of the training envs).
        batch_size: 64 in the paper.
        cache_features: compute the frozen encoder's multi-scale features once, with the
            model's own base encoder (:meth:`use_feature_cache`); incompatible with ``augment``.
        augment: colour jitter (and rotation if ``augment.degrees`` > 0) on [0, 1] images.
        num_workers: DataLoader workers.
    """

    def __init__(
        self,
        train_store: str,
        val_store: str,
        batch_size: int = 64,
        cache_features: bool = False,
        augment: dict[str, float] | None = None,
        num_workers: int = 0,
    ) -> None:
        super().__init__()
        if cache_features and augment:
            raise ValueError("data.cache_features: cached features cannot be augmented; "
                             "set data.augment to null or cache_features to false")
        self.train_path, self.val_path = train_store, val_store
        self.batch_size, self.num_workers = batch_size, num_workers
        self.cache_features = cache_features
        self.augment = Augmentation(**augment) if augment else None
        self.lock = StoreLock([train_store, val_store], exclusive=False)

    def setup(self, stage: str | None = None) -> None:
        self.open_stores()

    def open_stores(self) -> None:
        """Share-lock and open the stores (idempotent; see ``TrajectoryDataModule``)."""
        with self.lock.hold():
            if not hasattr(self, "train_set"):
                self.train_set = TransitionDataset(TrajectoryStore(self.train_path),
                                                   augment=self.augment)
                self.val_set = TransitionDataset(TrajectoryStore(self.val_path))

    def teardown(self, stage: str | None = None) -> None:
        self.lock.release()

    @functools.cached_property
    def action_space(self) -> gymnasium.Space:
        """The training store's action space, whose actions the IDM head predicts (read as
        :attr:`~arp_lightning.data.datamodule.StoreDataModule.action_space` is)."""
        return action_space_of(self.train_path)

    def use_feature_cache(self, encoder: AdaptedEncoder) -> None:
        """Serve what ``encoder``'s image adapter reads, computed once, instead of frames."""
        self.setup()
        for dataset in (self.train_set, self.val_set):
            dataset.features = multiscale_feature_cache(dataset.store, encoder,
                                                        encoder.batch_size)

    def _loader(self, dataset: TransitionDataset, shuffle: bool) -> DataLoader:
        persistent = self.num_workers > 0
        return DataLoader(dataset, batch_size=self.batch_size,
                          **self.loader_order(dataset, self.batch_size, shuffle, self.num_workers),
                          num_workers=self.num_workers, persistent_workers=persistent)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set, shuffle=False)
