"""Shuffled training batches that a resumed fit replays exactly.

Lightning restores a stopped fit's weights, optimizer and loop counters, but neither the
random number generators nor the order of the epoch it stopped in: resumed from
``last.ckpt``, a fit would train on other batches (and other dropout masks) than the fit
that was never stopped, and one experiment job would name two different agents. A
DataModule built on :class:`ResumableShuffle` keeps, in every checkpoint, the seed of the
epoch's permutation, how many of its batches were trained on and the random states; a fit
resumed from it trains on the batches, and draws the random numbers, of the uninterrupted
one. The uninterrupted fit itself draws exactly as ``DataLoader(shuffle=True)`` does.

Random numbers a dataset draws in DataLoader workers (augmentations, augmented copies) are
replayed too where the dataset draws them through :class:`WorkerStreams`, in its attribute
``worker_streams``: the checkpoint also keeps the workers' base seed and how many epochs
they had built (:mod:`arp_lightning.data.worker_streams`).
"""

from __future__ import annotations

import random
from collections.abc import Iterator, Sized
from typing import Any

import numpy as np
import torch
from torch.utils.data import RandomSampler

from arp_lightning.data.worker_streams import StoppedAt, WorkerStreams


def random_states() -> dict[str, Any]:
    """The global generators of torch (CPU and CUDA), numpy and Python, as plain values a
    ``weights_only`` checkpoint load accepts."""
    kind, key, position, has_gauss, gauss = np.random.get_state()
    return {"torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "numpy": [kind, key.tolist(), position, has_gauss, gauss],
            "python": random.getstate()}


def set_random_states(states: dict[str, Any]) -> None:
    """Put back what :func:`random_states` took."""
    torch.set_rng_state(states["torch"])
    if states["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])
    kind, key, position, has_gauss, gauss = states["numpy"]
    np.random.set_state((kind, np.asarray(key, dtype=np.uint32), position, has_gauss, gauss))
    version, internal, gauss = states["python"]
    random.setstate((version, tuple(internal), gauss))


class ResumableRandomSampler(RandomSampler):
    """``RandomSampler``'s permutation, drawn the same way (a seed from torch's global
    generator when iteration starts), keeping that seed (:attr:`seed`); :meth:`resume` makes
    the next iteration put the random states back first, then replay a given seed's
    permutation from a given index."""

    def __init__(self, data_source: Sized) -> None:
        super().__init__(data_source)
        self.seed: int | None = None
        self._resume: tuple[int | None, int, dict[str, Any] | None] | None = None

    def resume(self, seed: int | None, skip: int, states: dict[str, Any] | None) -> None:
        """At the next iteration: set ``states`` (if any), then play ``seed``'s permutation
        without its first ``skip`` indices (``seed`` None: draw a new one, as usual)."""
        self._resume = (seed, skip, states)

    def __iter__(self) -> Iterator[int]:
        seed, skip, states = self._resume or (None, 0, None)
        self._resume = None
        if states is not None:
            set_random_states(states)
        if seed is None:
            seed = int(torch.empty((), dtype=torch.int64).random_().item())
        self.seed = seed
        generator = torch.Generator()
        generator.manual_seed(seed)
        yield from torch.randperm(len(self.data_source), generator=generator).tolist()[skip:]


class ResumableShuffle:
    """For a LightningDataModule: :meth:`shuffled` gives its training loader's sampler, and
    the DataModule's checkpoint state (``state_dict`` / ``load_state_dict``, which Lightning
    saves and restores) is what that sampler needs to go on where a stopped fit stopped."""

    _sampler: ResumableRandomSampler | None = None
    _resumed: dict[str, Any] | None = None
    _resuming = False
    _worker_seed: int | None = None

    def loader_order(self, dataset: Sized, batch_size: int, shuffle: bool,
                     workers: int) -> dict[str, Any]:
        """A DataLoader's ``sampler`` and ``generator``: :meth:`shuffled` for a training
        loader, :meth:`validation_generator` for the other."""
        if shuffle:
            return {"sampler": self.shuffled(dataset, batch_size, workers)}
        return {"generator": self.validation_generator(workers > 0)}

    def shuffled(self, dataset: Sized, batch_size: int, workers: int) -> ResumableRandomSampler:
        """The training sampler of a loader with ``workers`` (persistent) workers; after
        :meth:`load_state_dict`, one that resumes, and the dataset's
        :class:`WorkerStreams` with it.

        Where the random states go back depends on when the uninterrupted fit drew next:
        stopped inside an epoch, its loader had already drawn that epoch's worker seed and
        permutation, so the states go back when the sampler starts (after the resumed
        loader's own draw) and the saved permutation is replayed past the batches done; at
        an epoch's end it draws both next, so they go back now, before the loader is
        iterated (with persistent workers, which draw no new worker seed, when the sampler
        starts)."""
        self._sampler = ResumableRandomSampler(dataset)
        state, self._resumed = self._resumed, None
        if state is not None:
            streams = getattr(dataset, "worker_streams", None)
            if isinstance(streams, WorkerStreams) and workers and "worker_seed" in state:
                streams.resume(StoppedAt(state["worker_seed"], state["epochs"],
                                         state["batches"], len(dataset), batch_size, workers))
            if state["batches"] > 0:
                self._sampler.resume(state["seed"], state["batches"] * batch_size,
                                     state["random_states"])
            elif workers:
                self._sampler.resume(None, 0, state["random_states"])
            else:
                set_random_states(state["random_states"])
        return self._sampler

    def validation_generator(self, persistent_workers: bool) -> torch.Generator | None:
        """The validation loader's generator. Persistent workers draw their seed once, from
        the global generator, at the fit's first validation (its sanity check); a resumed fit
        runs none, and its validation workers draw from a generator of their own, leaving
        the global one as the uninterrupted fit left it."""
        return torch.Generator() if self._resuming and persistent_workers else None

    def state_dict(self) -> dict[str, Any]:
        trainer = getattr(self, "trainer", None)
        if self._sampler is None or self._sampler.seed is None or trainer is None:
            return {}  # no fit, or a distributed one, whose sampler Lightning replaced
        done = trainer.fit_loop.epoch_loop.batch_progress.current.processed
        whole = done >= trainer.num_training_batches
        state = {"seed": self._sampler.seed, "batches": 0 if whole else done,
                 "random_states": random_states()}
        # persistent workers keep their iterator, which drew their base seed; a resumed
        # fit's workers replay the stopped fit's
        iterator = getattr(trainer.train_dataloader, "_iterator", None)
        seed = self._worker_seed if self._resuming else getattr(iterator, "_base_seed", None)
        if seed is not None:
            state |= {"worker_seed": seed, "epochs": trainer.current_epoch + whole}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._resumed = dict(state) if state else None
        self._resuming = bool(state)
        self._worker_seed = state.get("worker_seed") if state else None
