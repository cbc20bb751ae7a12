"""Fine-tuning throughput: samples/s with cached multi-scale features vs recomputing them.

    .venv/bin/python bench/bench_finetune.py --store data/maze_i/train.h5 --steps 30

Both paths train the same AdapterFinetuner (paper sizes: 1024-unit adapters, batch 64)
on the same store; the frame path runs the frozen encoder on every sample of every step,
the cached path computes each frame's features once (the one-off cost is reported too).
"""

from __future__ import annotations

import argparse
import time

import torch

import arp_lightning  # noqa: F401
from arp_lightning.data.finetune_data import FinetuneDataModule
from arp_lightning.models.adapter_finetuner import AdapterFinetuner
from arp_lightning.store import TrajectoryStore


def endless(loader):
    while True:
        yield from loader


def samples_per_second(model, loader, steps: int) -> float:
    opt = model.configure_optimizers()
    batches = endless(loader)
    next_batch = lambda: next(batches)  # noqa: E731
    model.train()
    model.losses(next_batch())["loss"].backward()  # warm-up
    t0, n = time.perf_counter(), 0
    for _ in range(steps):
        batch = next_batch()
        opt.zero_grad()
        model.losses(batch)["loss"].backward()
        opt.step()
        n += len(batch["action"])
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default="data/maze_i/train.h5")
    ap.add_argument("--encoder", default="mini_clip")
    ap.add_argument("--checkpoint", default=None, help="mini-CLIP checkpoint (default: random)")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    store = TrajectoryStore(args.store)
    model = AdapterFinetuner({"name": args.encoder, "checkpoint": args.checkpoint},
                             store.instruction, action_dim=int(store.action_space.n))
    results = {}
    for cached in (False, True):
        dm = FinetuneDataModule(args.store, args.store, batch_size=64, cache_features=cached)
        t0 = time.perf_counter()
        if cached:
            dm.use_feature_cache(model.encoder)
        else:
            dm.setup()
        setup = time.perf_counter() - t0
        loader = torch.utils.data.DataLoader(dm.train_set, batch_size=64, shuffle=True)
        results[cached] = samples_per_second(model, loader, args.steps)
        print(f"cached={cached}: {results[cached]:.0f} samples/s (setup {setup:.1f} s for the "
              f"train and val caches, {store.num_steps} steps in the store)")
    print(f"cached / recomputed: {results[True] / results[False]:.1f}x")


if __name__ == "__main__":
    main()
