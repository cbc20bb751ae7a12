"""Trajectory-store benchmark: bytes on disk per frame, random 4-step window reads per second.

    .venv/bin/python bench/bench_store.py --env arp/MazeI-train-v0 --episodes 40

Frames come from the named environment under random actions (realistic, compressible
frames); each compression setting is written once and read back from one process and
from a DataLoader with 2 workers.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch

import arp_lightning  # noqa: F401  (registers the env ids)
from arp_lightning.store import StoreWriter, TrajectoryStore

WINDOW = 4


def random_episodes(env_id: str, episodes: int, max_steps: int, seed: int):
    env = gymnasium.make(env_id)
    rng = np.random.default_rng(seed)
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        frames, actions = [obs], []
        for _ in range(max_steps):
            a = int(rng.integers(env.action_space.n))
            obs, _, term, trunc, _ = env.step(a)
            frames.append(obs)
            actions.append(a)
            if term or trunc:
                break
        yield np.stack(frames), np.asarray(actions), env.action_space


def write(path: Path, episodes, compression: str | None, level: int | None) -> int:
    frames0, _, space = episodes[0]
    with StoreWriter(path, env_id="bench", instruction="bench", action_space=space,
                     frame_shape=frames0.shape[1:], compression=compression,
                     compression_opts=level) as w:
        for frames, actions, _ in episodes:
            w.add_episode(frames, actions, np.zeros(len(actions)), True, False, True, 0)
    return path.stat().st_size


class RandomWindows(torch.utils.data.Dataset):
    def __init__(self, store: TrajectoryStore, count: int, seed: int) -> None:
        self.store, self.count = store, count
        rng = np.random.default_rng(seed)
        eligible = np.flatnonzero(store.lengths >= WINDOW)
        self.eps = rng.choice(eligible, count)
        self.starts = [int(rng.integers(store.lengths[e] - WINDOW + 1)) for e in self.eps]

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, i: int):
        return self.store.window(int(self.eps[i]), self.starts[i], WINDOW, keys=("frames",))


def reads_per_second(store: TrajectoryStore, count: int, workers: int) -> float:
    loader = torch.utils.data.DataLoader(RandomWindows(store, count, 0), batch_size=32,
                                         num_workers=workers)
    t0 = time.perf_counter()
    for _ in loader:
        pass
    return count / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="arp/MazeI-train-v0")
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--max-steps", type=int, default=200)
    ap.add_argument("--reads", type=int, default=4000)
    args = ap.parse_args()
    torch.set_num_threads(1)
    episodes = list(random_episodes(args.env, args.episodes, args.max_steps, seed=0))
    n = sum(len(a) for _, a, _ in episodes)
    raw = int(np.prod(episodes[0][0].shape[1:]))
    print(f"{args.env}: {args.episodes} episodes, {n} steps, raw frame {raw} bytes")
    print("| compression | bytes/frame | ratio | windows/s, 1 process | windows/s, 2 workers |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, comp, level in (("gzip-4 (default)", "gzip", 4), ("lzf", "lzf", None),
                                  ("none", None, None)):
            path = Path(tmp) / f"{name.split()[0]}.h5"
            size = write(path, episodes, comp, level)
            # frames = steps + one final frame per episode
            per_frame = size / (n + len(episodes))
            store = TrajectoryStore(path)
            one = reads_per_second(store, args.reads, 0)
            two = reads_per_second(store, args.reads, 2)
            store.close()
            print(f"| {name} | {per_frame:.0f} | {raw / per_frame:.1f}x | {one:.0f} | {two:.0f} |")


if __name__ == "__main__":
    main()
