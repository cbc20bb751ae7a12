"""The random numbers a training loader's workers draw, replayed where a resumed fit stopped.

Under ``seed_everything(workers=True)`` (``arp fit`` sets it), worker ``w`` of a DataLoader
with ``W`` workers seeds its generator from the loader's base seed and ``w``, and the loader
hands an epoch's batches out in turn: worker ``w`` builds batches ``w, w + W, ...`` of every
epoch and draws their augmentations (or augmented copies) from its own stream, in that
order. A fit resumed at batch ``b`` of an epoch has fresh workers under a new base seed, and
its first batch goes to worker 0. :class:`WorkerStreams` gives each batch a resumed fit's
workers build the stream the uninterrupted fit drew that batch from, advanced past every
batch that stream drew before, so augmented windows are replayed exactly too
(:mod:`arp_lightning.data.resumable_shuffle` keeps the order of the batches).

The replay holds for fits that run whole epochs or stop at ``max_steps``, as ``arp fit``'s
do; a ``limit_train_batches`` below an epoch would leave prefetched batches uncounted.
"""

from __future__ import annotations

import math
import os
import random
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from lightning.fabric.utilities.seed import pl_worker_init_function
from torch.utils.data import get_worker_info


@dataclass(frozen=True)
class StoppedAt:
    """Where a stopped fit's training loader was: its workers' base seed, the whole epochs
    and the batches of the next it had built, of ``length`` samples in batches of
    ``batch_size`` shared among ``workers`` workers."""

    base_seed: int
    epochs: int
    batches: int
    length: int
    batch_size: int
    workers: int

    @property
    def batches_per_epoch(self) -> int:
        return math.ceil(self.length / self.batch_size)

    def size_of_batch(self, position: int) -> int:
        """How many samples batch ``position`` of an epoch holds (the last one: the rest)."""
        return min(self.batch_size, self.length - position * self.batch_size)


def worker_stream(base_seed: int, worker: int) -> torch.Generator:
    """The generator that worker ``worker`` of a loader with ``base_seed`` draws from: seeded
    as the DataLoader seeds it, then as Lightning's ``pl_worker_init_function`` reseeds it
    where ``seed_everything(workers=True)`` asked for that (Lightning adds it to a loader
    without a ``worker_init_fn`` of its own, as this package's loaders are). The process's
    own generators are left as they were."""
    # not resumable_shuffle.random_states(): it reads CUDA's states, which a forked worker
    # must not initialise
    states = torch.get_rng_state(), np.random.get_state(), random.getstate()
    try:
        torch.manual_seed(base_seed + worker)
        if int(os.environ.get("PL_SEED_WORKERS", 0)):
            pl_worker_init_function(worker)
        generator = torch.Generator()
        generator.set_state(torch.get_rng_state())
    finally:
        torch.set_rng_state(states[0])
        np.random.set_state(states[1])
        random.setstate(states[2])
    return generator


class WorkerStreams:
    """The generator for each batch a dataset builds in a training loader's workers.

    ``draws(n, generator)`` is everything the dataset draws for a batch of ``n`` samples;
    it is called here to replay the batches a stream drew before the stop. In the main
    process and in a fit that never stopped, :meth:`generator` is None: the worker's own
    generator, as seeded, is the uninterrupted fit's stream.
    """

    def __init__(self, draws: Callable[[int, torch.Generator], object]) -> None:
        self.draws = draws
        self.stopped: StoppedAt | None = None
        self._built = 0
        self._stream: torch.Generator | None = None

    def resume(self, stopped: StoppedAt) -> None:
        """Draw as the uninterrupted fit did from ``stopped`` on (set before the workers
        start, which copy the dataset)."""
        self.stopped, self._built, self._stream = stopped, 0, None

    def generator(self) -> torch.Generator | None:
        """The generator of the next batch this worker builds; called once per batch."""
        worker = get_worker_info()
        if self.stopped is None or worker is None:
            return None
        s = self.stopped
        # the stopped epoch's rest goes round from worker 0 at its batch s.batches
        rest = len(range(worker.id, s.batches_per_epoch - s.batches, s.workers))
        if self._built == rest:  # the next epochs go round from worker 0 at batch 0
            self._stream = self.replayed(worker.id, s.epochs + 1, 0)
        elif self._built == 0:
            self._stream = self.replayed((s.batches + worker.id) % s.workers, s.epochs,
                                         s.batches)
        self._built += 1
        return self._stream

    def replayed(self, stream: int, epochs: int, batches: int) -> torch.Generator:
        """Stream ``stream`` past its draws in ``epochs`` whole epochs and in the first
        ``batches`` batches of the next."""
        s = self.stopped
        generator = worker_stream(s.base_seed, stream)
        every_epoch = range(stream, s.batches_per_epoch, s.workers)
        for position in [*every_epoch] * epochs + [*range(stream, batches, s.workers)]:
            self.draws(s.size_of_batch(position), generator)
        return generator
