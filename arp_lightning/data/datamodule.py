"""Training windows over labelled trajectory stores (paper section 3.2 and appendix A).

A sample is the context of K steps ending at step t of an episode: for each step its
observation (the last S frames stacked), the return-to-go R from a named label, the
expert action (an integer for a Discrete action space, a float vector for a Box one), the
timestep, and a mask that is False on positions before the episode started (those are
zeros, never repeated frames). K may exceed an episode's length (the RSSM's sequence
windows): a window then holds the whole episode so far, right-aligned. Windows are read
from the HDF5 store per sample, so DataLoader workers stream the data instead of loading
it into memory. Training windows of cached features with an ``augment`` read one of the
augmented copies ``arp label`` cached (``augment_patch_tokens``), one draw per window.
"""

from __future__ import annotations

import functools
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple

import gymnasium
import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from arp_lightning.data.resumable_shuffle import ResumableShuffle
from arp_lightning.data.worker_streams import WorkerStreams
from arp_lightning.models.policy import stack_frames
from arp_lightning.store import StoreError, StoreLock, TrajectoryStore


@dataclass(frozen=True)
class Augmentation:
    """Colour jitter on [0, 1] pixel values, a small rotation and a random shift of up to
    ``shift`` pixels along each axis (DrQ's pad-and-crop, Kostrikov et al. 2021, with the
    border pixels repeated), one draw per window."""

    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.3
    hue: float = 0.05
    degrees: float = 5.0
    shift: int = 0

    def record(self) -> dict[str, float]:
        """The settings as cached features record them; ``shift`` only where it is on, so
        the caches drawn before it existed keep their fingerprints."""
        settings = asdict(self)
        if not self.shift:
            del settings["shift"]
        return settings

    def draw(self, generator: torch.Generator | None = None) -> AugmentationDraw:
        """One window's parameters, drawn from ``generator`` (None: torch's own)."""

        def uniform(low: float, high: float) -> float:
            return float(low + (high - low) * torch.rand((), generator=generator))

        factors = [uniform(1 - self.brightness, 1 + self.brightness),
                   uniform(1 - self.contrast, 1 + self.contrast),
                   uniform(1 - self.saturation, 1 + self.saturation),
                   uniform(-self.hue, self.hue), uniform(-self.degrees, self.degrees)]
        shift = tuple(int(torch.randint(-self.shift, self.shift + 1, (), generator=generator))
                      for _ in range(2)) if self.shift else (0, 0)
        return AugmentationDraw(*factors, *shift)

    def apply(self, frames: torch.Tensor, draw: AugmentationDraw) -> torch.Tensor:
        """``uint8`` frames ``[N, H, W, 3]`` augmented with one draw for all N."""
        import torchvision.transforms.v2.functional as TF

        x = frames.permute(0, 3, 1, 2).float() / 255.0
        x = TF.adjust_brightness(x, draw.brightness)
        x = TF.adjust_contrast(x, draw.contrast)
        x = TF.adjust_saturation(x, draw.saturation)
        x = TF.adjust_hue(x, draw.hue)
        x = TF.rotate(x, draw.degrees)
        if self.shift:
            x = shifted(x, draw.dx, draw.dy, self.shift)
        return (x.clamp(0, 1) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1)

    def __call__(self, frames: torch.Tensor, generator: torch.Generator | None = None):
        """Augment ``uint8`` frames ``[N, H, W, 3]`` with the same parameters for all N."""
        return self.apply(frames, self.draw(generator))


class AugmentationDraw(NamedTuple):
    """One draw of :class:`Augmentation`: the colour factors, the angle and the shift."""

    brightness: float
    contrast: float
    saturation: float
    hue: float
    degrees: float
    dx: int
    dy: int


def shifted(x: torch.Tensor, dx: int, dy: int, pad: int) -> torch.Tensor:
    """Frames ``[N, C, H, W]`` moved ``dx`` pixels right and ``dy`` down, the border pixels
    repeated into the space they leave (``|dx|, |dy| <= pad``)."""
    h, w = x.shape[-2:]
    padded = torch.nn.functional.pad(x, (pad, pad, pad, pad), mode="replicate")
    return padded[..., pad - dy : pad - dy + h, pad - dx : pad - dx + w]


def augmented_features_name(features: str) -> str:
    """Where ``arp label`` caches the augmented copies of the ``features`` cache."""
    return f"{features}_augmented"


class TrajectoryWindows(Dataset):
    """Every step of every episode of one store as the end of a K-step window."""

    def __init__(
        self,
        path: str | Path,
        label: str | None,
        features: str | None = None,
        context_length: int = 4,
        frame_stack: int = 1,
        goal: bool = False,
        augment: Augmentation | None = None,
    ) -> None:
        if context_length < 1 or frame_stack < 1:
            raise ValueError(
                f"context_length and frame_stack must be >= 1, got {context_length}, {frame_stack}"
            )
        self.store = TrajectoryStore(path)
        self.label, self.features = label, features
        self.context_length, self.frame_stack = context_length, frame_stack
        self.goal = goal
        # pixels are augmented here; cached features come augmented from `arp label`
        self.augment = augment if features is None else None
        cached = (augmented_features_name(features) if features and augment else features)
        self.input_key = f"features/{cached}" if features else "frames"
        if label is not None:
            self.store.label_attrs(label)
        if features is not None and (attrs := self.store.features_attrs(cached)) is None:
            raise StoreError(
                f"{self.store.path}: no cached features '{cached}' (run `arp label` with "
                + ("caches.augment_patch_tokens equal to data.augment" if augment else
                   "caches enabled") + ", or set data.features to null to compute them)"
            )
        self.copies = int(attrs["copies"]) if features and augment else None
        if self.copies is not None and json.loads(attrs["augment"]) != augment.record():
            raise StoreError(
                f"{self.store.path}: features '{cached}' were drawn with augment "
                f"{attrs['augment']}, not data.augment's {json.dumps(augment.record())}; run "
                "`arp label` with caches.augment_patch_tokens equal to data.augment"
            )
        # per-step scalars are small (bytes per step); only frames / features are streamed
        self.actions = self.store.read("actions")
        # integer ids of a Discrete space -> long [K]; Box (continuous) actions -> float [K, d]
        self.action_dtype = torch.float32 if self.actions.dtype.kind == "f" else torch.long
        # what a policy imitates: the expert's intended action where it executed a deliberate
        # mistake (a recovery demonstration's wrong move, DART's label), else the action
        key = self.store.intended_actions_key
        self.target_actions = self.store.read(key) if key else self.actions
        self.returns = self.store.read(f"labels/{label}/return") if label else None
        # GC-InstructRL's goal image (appendix B): each demonstration's final frame o_T
        self.goal_frames = self.store.read("final_frames") if goal else None
        self.worker_streams = WorkerStreams(self.random_draws)

    def __len__(self) -> int:
        return self.store.num_steps

    def random_draws(self, n: int, generator: torch.Generator | None) -> list | None:
        """What a batch of ``n`` windows draws, in order: an augmentation for each, or the
        augmented copy each reads (None: nothing)."""
        if self.augment is not None:
            return [self.augment.draw(generator) for _ in range(n)]
        if self.copies is not None:
            return torch.randint(self.copies, (n,), generator=generator).tolist()
        return None

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        return {key: value[0] for key, value in self.__getitems__([index]).items()}

    def __getitems__(self, indices: list[int]) -> dict[str, torch.Tensor]:
        """A whole batch: one HDF5 read per window, everything else vectorized."""
        k, s = self.context_length, self.frame_stack
        span = k + s - 1
        index = np.asarray(indices, np.int64)
        episodes, steps = self.store.episode_of_step[index], self.store.step_in_episode[index]
        starts = np.maximum(0, steps - span + 1)
        pads = span - (steps - starts + 1)
        windows = [
            torch.from_numpy(self.store.window(int(e), int(a), int(t - a + 1),
                                               (self.input_key,))[self.input_key])
            for e, a, t in zip(episodes, starts, steps, strict=True)
        ]
        if self.augment is not None or self.copies is not None:
            draws = self.random_draws(len(windows), self.worker_streams.generator())
            windows = [self.augment.apply(w, d) if self.augment is not None else w[:, d]
                       for w, d in zip(windows, draws, strict=True)]
        per_frame = windows[0].new_zeros((len(index), span, *windows[0].shape[1:]))
        for row, (w, pad) in enumerate(zip(windows, pads, strict=True)):
            per_frame[row, pad:] = w
        offset = np.arange(span)[None] - span + 1  # position j holds step t - span + 1 + j
        valid = offset + steps[:, None] >= 0
        # per_frame is already zero before each episode's start: with one frame per position
        # the stack is a view, with more it is stack_frames' copy
        frames = (per_frame[:, :, None] if s == 1
                  else stack_frames(per_frame, torch.from_numpy(valid), s))
        rows = np.where(valid, self.store.offsets[episodes][:, None] + steps[:, None] + offset, 0)

        def last_k(values: np.ndarray, dtype: torch.dtype) -> torch.Tensor:
            picked = values[rows]
            keep = valid.reshape(*valid.shape, *([1] * (picked.ndim - 2)))
            return torch.from_numpy(np.where(keep, picked, 0)[:, -k:]).to(dtype)

        batch = {
            self.input_key.split("/")[0]: frames,
            "actions": last_k(self.actions, self.action_dtype),
            "target_actions": last_k(self.target_actions, self.action_dtype),
            "returns": (last_k(self.returns, torch.float32) if self.returns is not None
                        else torch.zeros(len(index), k)),
            "timesteps": torch.from_numpy(np.maximum(steps[:, None] + offset, 0)[:, -k:]),
            "mask": torch.from_numpy(valid[:, -k:]),
        }
        if self.goal_frames is not None:
            batch["goal"] = torch.from_numpy(self.goal_frames[episodes])
        return batch


def action_space_of(path: str | Path) -> gymnasium.Space:
    """The action space a store records, the store closed again."""
    store = TrajectoryStore(path)
    try:
        return store.action_space
    finally:
        store.close()


def already_batched(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The DataLoader's collate step: :meth:`TrajectoryWindows.__getitems__` built the batch."""
    return batch


class StoreDataModule(ResumableShuffle, pl.LightningDataModule):
    """Train / val datasets over trajectory stores; Lightning shards them under DDP.

    The stores are opened and share-locked on :meth:`setup` (``arp label`` waits for the
    fit; a fit does not start while ``arp label`` writes them) until :meth:`teardown`.
    Subclasses save their hyperparameters (``train``, ``val``, ``batch_size``,
    ``num_workers`` among them) and build a store's dataset in :meth:`dataset`, one whose
    ``__getitems__`` builds whole batches.
    """

    def __init__(self, train: str, val: str | None) -> None:
        super().__init__()
        self.train_set: Dataset | None = None
        self.val_set: Dataset | None = None
        self.lock = StoreLock([p for p in (train, val) if p], exclusive=False)

    def dataset(self, path: str, train: bool) -> Dataset:
        raise NotImplementedError

    def setup(self, stage: str | None = None) -> None:
        self.open_stores()

    def open_stores(self) -> None:
        """Lock and open the stores (idempotent); ``arp fit`` calls it before the trainer
        starts, so a missing or busy store stops the run before anything is written."""
        with self.lock.hold():
            if self.train_set is None:
                self.train_set = self.dataset(self.hparams.train, train=True)
            if self.val_set is None and self.hparams.val:
                self.val_set = self.dataset(self.hparams.val, train=False)

    def teardown(self, stage: str | None = None) -> None:
        self.lock.release()

    @property
    def train_store(self) -> TrajectoryStore:
        self.setup()
        return self.train_set.store

    @functools.cached_property
    def action_space(self) -> gymnasium.Space:
        """The training store's action space, which the model predicts: ``arp fit`` links
        it into the model as it builds them (:mod:`arp_lightning.lightning_cli`), so it is
        read without locking the stores, which :meth:`open_stores` does later."""
        return action_space_of(self.hparams.train)

    def _loader(self, dataset: Dataset, shuffle: bool) -> DataLoader:
        workers, batch_size = self.hparams.num_workers, self.hparams.batch_size
        return DataLoader(
            dataset,
            batch_size=batch_size,
            **self.loader_order(dataset, batch_size, shuffle, workers),
            num_workers=workers,
            persistent_workers=workers > 0,
            collate_fn=already_batched,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, shuffle=True)

    def val_dataloader(self) -> DataLoader | list:
        return self._loader(self.val_set, shuffle=False) if self.val_set is not None else []


class TrajectoryDataModule(StoreDataModule):
    """Train / val windows from their stores (:class:`StoreDataModule`).

    ``label`` names the return label (``labels/<label>/return``; None for BC, which uses
    no returns); ``features`` names a ``features/<name>`` cache to read instead of frames;
    ``augment`` is applied to the training windows only: to their frames, or, with
    ``features``, by reading one of the augmented copies ``arp label`` cached.
    """

    def __init__(
        self,
        train: str,
        val: str | None = None,
        label: str | None = "arp",
        features: str | None = None,
        context_length: int = 4,
        frame_stack: int = 1,
        goal: bool = False,
        augment: Augmentation | None = None,
        batch_size: int = 64,
        num_workers: int = 2,
    ) -> None:
        super().__init__(train, val)
        self.save_hyperparameters()
        # the argument itself: under LightningCLI, hparams hold the config's plain dict
        self.augment = augment

    def dataset(self, path: str, train: bool) -> TrajectoryWindows:
        h = self.hparams
        return TrajectoryWindows(path, h.label, h.features, h.context_length, h.frame_stack,
                                 h.goal, self.augment if train else None)
