"""Training throughput and memory of ARP-DT with the streaming TrajectoryDataModule.

    .venv/bin/python bench/bench_train.py [--episodes 100] [--input patches|features|frames]

1. samples/s training on the DataModule (HDF5 windows, several workers) against the same
   model on the same windows preloaded as in-memory tensors (target: at least 0.8x);
2. peak memory (this process plus its largest worker) training on a store with 10x more
   episodes (target: at most 1.2x).
Stores are synthetic (random 64x64 frames, mini-CLIP-sized embeddings and 8 x 8 x 128
float16 patch tokens, 40 steps per episode): the data path does not depend on what the
frames show.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

from arp_lightning.data.datamodule import TrajectoryDataModule
from arp_lightning.data.store import StoreWriter, write_step_group
from arp_lightning.encoder import build_encoder
from arp_lightning.models.arp_dt import ARPDecisionTransformer

STEPS_PER_EPISODE = 40
MINI_CLIP = {"name": "mini_clip", "checkpoint": None}
POLICIES = {
    "patches": {"name": "frozen_patch_tokens", "encoder": MINI_CLIP, "channels": 32,
                "out_dim": 128},
    "features": {"name": "frozen_features", "encoder": MINI_CLIP, "hidden_dim": 256,
                 "out_dim": 128},
    "frames": {"name": "impala_cnn", "channels": [16, 32, 32], "out_dim": 256},
}


def synthetic_store(path: Path, episodes: int, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    with StoreWriter(path, env_id="bench", instruction="bench", action_space=spaces.Discrete(15),
                     frame_shape=(64, 64, 3)) as w:
        for _ in range(episodes):
            t = STEPS_PER_EPISODE
            w.add_episode(rng.integers(0, 256, (t + 1, 64, 64, 3), dtype=np.uint8),
                          rng.integers(0, 15, t), np.zeros(t), True, False, True, 0)
    n = episodes * STEPS_PER_EPISODE
    returns = np.tile(np.linspace(1, 0, STEPS_PER_EPISODE, dtype=np.float32), episodes)
    write_step_group(path, "labels", "arp", {"reward": np.ones(n, np.float32), "return": returns},
                     {})
    encoder = build_encoder(MINI_CLIP)
    write_step_group(path, "features", "mini_clip",
                     rng.standard_normal((n, encoder.embed_dim)).astype(np.float32), {})
    grid = encoder.encode_patch_tokens(np.zeros((1, 64, 64, 3), np.uint8)).shape[1:]
    write_step_group(path, "features", "mini_clip_patches",
                     rng.standard_normal((n, *grid)).astype(np.float16), {})
    return path


def model(input_kind: str) -> ARPDecisionTransformer:
    torch.manual_seed(0)
    return ARPDecisionTransformer(obs_encoder=POLICIES[input_kind], dropout=0.0)


def datamodule(store: Path, input_kind: str, workers: int) -> TrajectoryDataModule:
    caches = {"patches": "mini_clip_patches", "features": "mini_clip"}
    dm = TrajectoryDataModule(str(store), label="arp", features=caches.get(input_kind),
                              batch_size=64, num_workers=workers)
    dm.setup("fit")
    return dm


def train_steps(policy: ARPDecisionTransformer, batches, steps: int) -> float:
    """Samples/s of ``steps`` AdamW steps over ``batches`` (after 3 warm-up steps)."""
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    it = iter(batches)
    seen, started = 0, None
    for step in range(steps + 3):
        if step == 3:
            started = time.perf_counter()
        batch = next(it)
        loss = policy.loss(batch)[0]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        seen += len(batch["mask"]) if step >= 3 else 0
    return seen / (time.perf_counter() - started)


def in_memory_batches(dm: TrajectoryDataModule, steps: int):
    """The same windows, read once into tensors, then served by slicing (no I/O)."""
    ds = dm.train_set
    order = torch.randperm(len(ds))[: 64 * (steps + 3)]
    samples = [ds[int(i)] for i in order]
    stacked = {k: torch.stack([s[k] for s in samples]) for k in samples[0]}
    for a in range(0, len(order), 64):
        yield {k: v[a : a + 64] for k, v in stacked.items()}


def throughput(store: Path, input_kind: str, steps: int, workers: int) -> dict:
    dm = datamodule(store, input_kind, workers)
    streamed = train_steps(model(input_kind), dm.train_dataloader(), steps)
    memory = train_steps(model(input_kind), in_memory_batches(dm, steps), steps)
    return {"datamodule_samples_per_s": streamed, "in_memory_samples_per_s": memory,
            "ratio": streamed / memory}


def peak_memory_run(store: str, input_kind: str, steps: int, workers: int) -> None:
    """Child process: train ``steps`` steps, print peak RSS (self, largest worker) in MiB."""
    train_steps(model(input_kind), datamodule(Path(store), input_kind, workers)
                .train_dataloader(), steps)
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps({"self_mib": own, "largest_worker_mib": child, "total_mib": own + child}))


def peak_memory(store: Path, input_kind: str, steps: int, workers: int) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--peak-memory-of", str(store), "--input", input_kind,
         "--steps", str(steps), "--workers", str(workers)],
        check=True, capture_output=True, text=True,
    ).stdout.strip().splitlines()[-1]
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--input", choices=sorted(POLICIES), default="patches")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--peak-memory-of", help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(max(1, torch.get_num_threads()))
    if args.peak_memory_of:
        peak_memory_run(args.peak_memory_of, args.input, args.steps, args.workers)
        return
    with tempfile.TemporaryDirectory() as tmp:
        small = synthetic_store(Path(tmp) / "small.h5", args.episodes)
        large = synthetic_store(Path(tmp) / "large.h5", 10 * args.episodes, seed=1)
        speed = throughput(small, args.input, args.steps, args.workers)
        mem_small = peak_memory(small, args.input, args.steps, args.workers)
        mem_large = peak_memory(large, args.input, args.steps, args.workers)
    result = {
        "input": args.input, "episodes": args.episodes, "workers": args.workers,
        "threads": torch.get_num_threads(), **speed,
        "peak_mib_small": mem_small["total_mib"], "peak_mib_10x": mem_large["total_mib"],
        "memory_ratio_10x": mem_large["total_mib"] / mem_small["total_mib"],
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
