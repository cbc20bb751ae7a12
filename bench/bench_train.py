"""Training throughput and memory of ARP-DT and ARP-RSSM with the streaming TrajectoryDataModule.

    .venv/bin/python bench/bench_train.py [--episodes 100] [--input patches|features|frames]
    .venv/bin/python bench/bench_train.py --model arp_rssm [--episodes 1000]

1. samples/s training on the DataModule (HDF5 windows, several workers) against the same
   model on the same windows preloaded as in-memory tensors (target: at least 0.8x; the best
   of three alternating rounds of ``--steps`` each), per
   second of wall time and, with ``--workers 0``, per second of the process's CPU time (the
   figure to compare on a shared machine);
2. peak memory (this process plus its largest worker) training on a store with 10x more
   episodes (target: at most 1.2x).
Stores are synthetic (random 64x64 frames): the data path does not depend on what the frames
show. ARP-DT (``--model arp_dt``, the default) reads CoinRun-like episodes of 40 steps with
Discrete(15) actions, 4-step windows of 64 and the ``--input`` it is given: mini-CLIP-sized
embeddings, 8 x 8 x 128 float16 patch tokens, or the frames. ARP-RSSM (``--model arp_rssm``)
reads Pick Up Cup-like episodes (4 keypoint steps, Box(4) actions, as data/pickup_cup_cpu) in
the sequence windows of configs/methods/arp_rssm.yaml (8 steps, 16 a batch), whose model
it trains; it reads the frames only.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from gymnasium import spaces

from arp_lightning.data.datamodule import TrajectoryDataModule
from arp_lightning.encoder import build_encoder
from arp_lightning.models.arp_dt import ARPDecisionTransformer, TransformerShape
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.store import StoreWriter, write_step_group

MINI_CLIP = {"name": "mini_clip", "checkpoint": None}
POLICIES = {
    "patches": {"name": "frozen_patch_tokens", "encoder": MINI_CLIP, "channels": 32,
                "out_dim": 128},
    "features": {"name": "frozen_features", "encoder": MINI_CLIP, "hidden_dim": 256,
                 "out_dim": 128},
    "frames": {"name": "impala_cnn", "channels": [16, 32, 32], "out_dim": 256},
}
CACHES = {"patches": "mini_clip_patches", "features": "mini_clip"}
RSSM_CONFIG = Path(__file__).resolve().parents[1] / "configs/methods/arp_rssm.yaml"


@dataclass(frozen=True)
class Setup:
    """A model, the windows it trains on and the synthetic episodes they are cut from."""

    steps_per_episode: int
    action_space: spaces.Space
    episodes: int  # the default store size (--episodes)
    data: dict  # TrajectoryDataModule arguments besides the store and the workers
    build: Callable[[], torch.nn.Module]


def dt_setup(input_kind: str) -> Setup:
    return Setup(40, spaces.Discrete(15), 100,
                 {"label": "arp", "features": CACHES.get(input_kind), "batch_size": 64},
                 lambda: ARPDecisionTransformer(obs_encoder=POLICIES[input_kind],
                                          transformer=TransformerShape(dropout=0.0)))


def rssm_setup() -> Setup:
    """configs/methods/arp_rssm.yaml's model and windows (not its optimizer schedule)."""
    config = yaml.safe_load(RSSM_CONFIG.read_text())
    data = {k: config["data"]["init_args"][k]
            for k in ("label", "features", "context_length", "frame_stack", "batch_size")}
    return Setup(4, spaces.Box(-1.0, 1.0, (4,), np.float32), 1000, data,
                 lambda: ARPRSSM(**config["model"]["init_args"],  # the data's windows, as
                                 context_length=data["context_length"],  # `arp fit` links them
                                 frame_stack=data["frame_stack"]))


def setup_of(model_kind: str, input_kind: str) -> Setup:
    return rssm_setup() if model_kind == "arp_rssm" else dt_setup(input_kind)


def synthetic_store(path: Path, setup: Setup, episodes: int, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    t, space = setup.steps_per_episode, setup.action_space
    with StoreWriter(path, env_id="bench", instruction="bench", action_space=space,
                     frame_shape=(64, 64, 3)) as w:
        for _ in range(episodes):
            actions = (rng.integers(0, space.n, t) if isinstance(space, spaces.Discrete)
                       else rng.uniform(-1, 1, (t, *space.shape)).astype(np.float32))
            w.add_episode(rng.integers(0, 256, (t + 1, 64, 64, 3), dtype=np.uint8),
                          actions, np.zeros(t), True, False, True, 0)
    n = episodes * t
    returns = np.tile(np.linspace(1, 0, t, dtype=np.float32), episodes)
    write_step_group(path, "labels", "arp", {"reward": np.ones(n, np.float32), "return": returns},
                     {})
    if setup.data["features"] is None:  # the model reads the frames
        return path
    encoder = build_encoder(MINI_CLIP)
    write_step_group(path, "features", "mini_clip",
                     rng.standard_normal((n, encoder.embed_dim)).astype(np.float32), {})
    grid = encoder.encode_patch_tokens(np.zeros((1, 64, 64, 3), np.uint8)).shape[1:]
    write_step_group(path, "features", "mini_clip_patches",
                     rng.standard_normal((n, *grid)).astype(np.float16), {})
    return path


def model(setup: Setup) -> torch.nn.Module:
    torch.manual_seed(0)
    return setup.build()


def datamodule(store: Path, setup: Setup, workers: int) -> TrajectoryDataModule:
    dm = TrajectoryDataModule(str(store), num_workers=workers, **setup.data)
    dm.setup("fit")
    return dm


def train_steps(policy: torch.nn.Module, batches, steps: int) -> tuple[float, float]:
    """Samples per second of ``steps`` AdamW steps over ``batches`` (after 3 warm-up steps),
    of wall time and of this process's CPU time (what a shared machine's load moves least;
    it leaves out DataLoader workers, so compare it with ``--workers 0``)."""
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    it = iter(batches)
    seen, started, cpu = 0, None, None
    for step in range(steps + 3):
        if step == 3:
            started, cpu = time.perf_counter(), time.process_time()
        batch = next(it)
        loss = policy.loss(batch)[0]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        seen += len(batch["mask"]) if step >= 3 else 0
    return seen / (time.perf_counter() - started), seen / (time.process_time() - cpu)


def in_memory_batches(dm: TrajectoryDataModule, steps: int):
    """The same windows, read once into tensors, then served by slicing (no I/O)."""
    ds, size = dm.train_set, dm.hparams.batch_size
    order = torch.randperm(len(ds))[: size * (steps + 3)]
    samples = [ds[int(i)] for i in order]
    stacked = {k: torch.stack([s[k] for s in samples]) for k in samples[0]}
    for a in range(0, len(order), size):
        yield {k: v[a : a + size] for k, v in stacked.items()}


def throughput(store: Path, setup: Setup, steps: int, workers: int, rounds: int = 3) -> dict:
    """The best of ``rounds`` alternating rounds of each path (a shared machine's load drifts
    between two long runs; alternating gives both paths the same drift)."""
    dm = datamodule(store, setup, workers)
    streamed, memory = [], []
    for _ in range(rounds):
        streamed.append(train_steps(model(setup), dm.train_dataloader(), steps))
        memory.append(train_steps(model(setup), in_memory_batches(dm, steps), steps))
    (wall, cpu), (memory_wall, memory_cpu) = (
        [max(r[i] for r in runs) for i in (0, 1)] for runs in (streamed, memory))
    return {"datamodule_samples_per_s": wall, "in_memory_samples_per_s": memory_wall,
            "ratio": wall / memory_wall, "datamodule_samples_per_cpu_s": cpu,
            "in_memory_samples_per_cpu_s": memory_cpu, "cpu_ratio": cpu / memory_cpu}


def peak_memory_run(store: str, setup: Setup, steps: int, workers: int) -> None:
    """Child process: train ``steps`` steps, print peak RSS (self, largest worker) in MiB."""
    train_steps(model(setup), datamodule(Path(store), setup, workers).train_dataloader(), steps)
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps({"self_mib": own, "largest_worker_mib": child, "total_mib": own + child}))


def peak_memory(store: Path, args: argparse.Namespace) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--peak-memory-of", str(store), "--model", args.model,
         "--input", args.input, "--steps", str(args.steps), "--workers", str(args.workers)],
        check=True, capture_output=True, text=True,
    ).stdout.strip().splitlines()[-1]
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", choices=("arp_dt", "arp_rssm"), default="arp_dt")
    parser.add_argument("--episodes", type=int,
                        help="episodes of the store (default: 100 for ARP-DT, 1000 for ARP-RSSM)")
    parser.add_argument("--input", choices=sorted(POLICIES),
                        help="ARP-DT's input (default: patches); ARP-RSSM's is always frames")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--peak-memory-of", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.model == "arp_rssm" and args.input not in (None, "frames"):
        parser.error("--model arp_rssm encodes and reconstructs the frames: --input frames")
    args.input = args.input or ("frames" if args.model == "arp_rssm" else "patches")
    setup = setup_of(args.model, args.input)
    torch.set_num_threads(max(1, torch.get_num_threads()))
    if args.peak_memory_of:
        peak_memory_run(args.peak_memory_of, setup, args.steps, args.workers)
        return
    episodes = args.episodes or setup.episodes
    with tempfile.TemporaryDirectory() as tmp:
        small = synthetic_store(Path(tmp) / "small.h5", setup, episodes)
        large = synthetic_store(Path(tmp) / "large.h5", setup, 10 * episodes, seed=1)
        speed = throughput(small, setup, args.steps, args.workers)
        mem_small = peak_memory(small, args)
        mem_large = peak_memory(large, args)
    result = {
        "model": args.model, "input": args.input, "episodes": episodes,
        "steps_per_episode": setup.steps_per_episode, "batch_size": setup.data["batch_size"],
        "workers": args.workers, "threads": torch.get_num_threads(), **speed,
        "peak_mib_small": mem_small["total_mib"], "peak_mib_10x": mem_large["total_mib"],
        "memory_ratio_10x": mem_large["total_mib"] / mem_small["total_mib"],
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
