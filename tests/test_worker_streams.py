"""A resumed loader's workers draw what the uninterrupted loader's drew, batch for batch
(:mod:`arp_lightning.data.worker_streams`)."""

import pytest
import torch
from lightning.fabric.utilities.seed import pl_worker_init_function
from torch.utils.data import DataLoader, Dataset, Sampler

from arp_lightning.data.worker_streams import StoppedAt, WorkerStreams

LENGTH, BATCH_SIZE, WORKERS, EPOCHS = 10, 4, 2, 3  # batches of 4, 4 and 2: three per epoch


class Draws(Dataset):
    """Samples that are nothing but a random draw each, taken through :class:`WorkerStreams`
    as the training datasets take their augmentations."""

    def __init__(self) -> None:
        self.worker_streams = WorkerStreams(self.random_draws)

    def __len__(self) -> int:
        return LENGTH

    def random_draws(self, n: int, generator: torch.Generator | None) -> list[int]:
        return torch.randint(1_000_000, (n,), generator=generator).tolist()

    def __getitems__(self, indices: list[int]) -> list[int]:
        return self.random_draws(len(indices), self.worker_streams.generator())


class InOrderFrom(Sampler):
    """The samples in order, the first epoch from sample ``start`` on."""

    def __init__(self, start: int) -> None:
        self.start = start

    def __iter__(self):
        start, self.start = self.start, 0
        yield from range(start, LENGTH)


def as_batch(batch: list[int]) -> list[int]:
    return batch


def loader(dataset: Draws, start: int, lightning_seeded: bool) -> DataLoader:
    return DataLoader(dataset, batch_size=BATCH_SIZE, sampler=InOrderFrom(start),
                      num_workers=WORKERS, persistent_workers=True, collate_fn=as_batch,
                      worker_init_fn=pl_worker_init_function if lightning_seeded else None)


@pytest.mark.parametrize("lightning_seeded", [False, True], ids=["torch", "seed_everything"])
def test_a_resumed_loader_draws_every_batch_as_the_uninterrupted_one(monkeypatch,
                                                                     lightning_seeded):
    # seed_everything(workers=True) sets it for the process; earlier tests may have
    if lightning_seeded:
        monkeypatch.setenv("PL_SEED_WORKERS", "1")
    else:
        monkeypatch.delenv("PL_SEED_WORKERS", raising=False)
    uninterrupted = loader(Draws(), 0, lightning_seeded)
    drawn = [batch for _ in range(EPOCHS) for batch in uninterrupted]
    base_seed = uninterrupted._iterator._base_seed
    per_epoch = len(drawn) // EPOCHS
    for epochs in range(EPOCHS - 1):
        for batches in range(per_epoch):
            dataset = Draws()
            dataset.worker_streams.resume(
                StoppedAt(base_seed, epochs, batches, LENGTH, BATCH_SIZE, WORKERS))
            resumed = loader(dataset, batches * BATCH_SIZE, lightning_seeded)
            redrawn = [batch for _ in range(EPOCHS - epochs) for batch in resumed]
            assert redrawn == drawn[epochs * per_epoch + batches:], (epochs, batches)


def test_without_a_resume_the_workers_draw_as_they_would_without_streams():
    """A fit that never stopped draws from each worker's own generator, as seeded."""

    class OwnGenerator(Draws):
        def __getitems__(self, indices: list[int]) -> list[int]:
            return torch.randint(1_000_000, (len(indices),)).tolist()

    assert Draws().worker_streams.generator() is None  # the main process
    drawn = [list(DataLoader(dataset, batch_size=BATCH_SIZE, num_workers=WORKERS,
                             collate_fn=as_batch, generator=torch.Generator().manual_seed(3)))
             for dataset in (Draws(), OwnGenerator())]
    assert drawn[0] == drawn[1] and len(set(map(tuple, drawn[0]))) == len(drawn[0])
