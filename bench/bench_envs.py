"""Environment throughput against real Procgen, expert demos per minute, store bytes per frame.

    .venv/bin/python bench/bench_envs.py maze
    .venv/bin/python bench/bench_envs.py coinrun --env-id arp/CoinRun-train-v0 \
        --expert coinrun_planner

Steps per second (random actions, rendering at 64x64, a batch of 64, one core) of our
batched ``VectorEnv`` and of Procgen's C++ game of the same name, measured in the same run,
both processes pinned to one CPU with one thread. Procgen comes from the ``procgen2`` wheel,
which needs numpy<2 and the old ``gym``, so it runs in its own virtual environment,
``bench/_procgen_venv``, that this script creates on first use (and reuses afterwards).
With ``--expert``, also: expert demonstrations per minute (single env, frames recorded) and
the bytes per frame of a store of those demonstrations (the store's default gzip level).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ONE_THREAD = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
os.environ.update(ONE_THREAD, TQDM_DISABLE="1")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

import arp_lightning  # noqa: E402, F401  (registers the env ids)
from arp_lightning.registry import EXPERTS  # noqa: E402
from arp_lightning.stages.collect import Split, collect_split  # noqa: E402
from arp_lightning.store import TrajectoryStore  # noqa: E402

DEFAULT_IDS = {"maze": "arp/MazeI-train-v0", "coinrun": "arp/CoinRun-train-v0"}
DEFAULT_EXPERTS = {"maze": "maze_bfs", "coinrun": "coinrun_planner"}
VENV = Path(__file__).resolve().parent / "_procgen_venv"
PROCGEN_REQUIREMENTS = ["procgen2==0.10.7", "numpy<2", "gym<0.26"]
CPU = 0

PROCGEN_SCRIPT = """
import json, sys, time
import numpy as np
from procgen import ProcgenEnv
game, num_envs, steps, mode = sys.argv[1:5]
num_envs, steps = int(num_envs), int(steps)
env = ProcgenEnv(num_envs=num_envs, env_name=game, num_threads=0, distribution_mode=mode)
env.reset()
rng = np.random.default_rng(0)
actions = rng.integers(0, 15, (steps, num_envs))
for a in actions[:50]:
    env.step(a)
start = time.perf_counter()
for a in actions:
    env.step(a)
print(json.dumps(steps * num_envs / (time.perf_counter() - start)))
"""


def pin_to_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {CPU})


class OursTimer:
    """Our batched env, built once, timed one repeat at a time."""

    def __init__(self, env_id: str, num_envs: int, steps: int) -> None:
        self.env = gymnasium.make_vec(env_id, num_envs=num_envs,
                                      vectorization_mode="vector_entry_point", frame_size=64)
        self.env.reset(seed=0)
        self.actions = np.random.default_rng(0).integers(0, 15, (steps, num_envs))
        for a in self.actions[:50]:
            self.env.step(a)

    def rate(self) -> float:
        start = time.perf_counter()
        for a in self.actions:
            self.env.step(a)
        return self.actions.size / (time.perf_counter() - start)


def procgen_python() -> Path:
    """The venv's python with procgen2 importable, creating the venv if needed."""
    python = VENV / "bin" / "python"
    if not python.exists():
        print(f"creating {VENV} for procgen2 ...", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    probe = subprocess.run([str(python), "-c", "import procgen"], capture_output=True)
    if probe.returncode != 0:
        subprocess.run([str(python), "-m", "pip", "install", "-q", *PROCGEN_REQUIREMENTS],
                       check=True)
    return python


def procgen_rate(python: Path, game: str, num_envs: int, steps: int, mode: str) -> float:
    """One timed repeat of Procgen's game (its own process, inheriting our one-CPU pinning)."""
    run = subprocess.run(
        [str(python), "-c", textwrap.dedent(PROCGEN_SCRIPT), game, str(num_envs), str(steps),
         mode],
        capture_output=True, text=True,
    )
    if run.returncode != 0:
        raise RuntimeError(f"procgen2 failed to run: {run.stderr.strip().splitlines()[-1:]}")
    return float(run.stdout.strip().splitlines()[-1])


def expert_figures(env_id: str, expert: str, episodes: int) -> dict[str, float]:
    env = gymnasium.make(env_id)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demos.h5"
        start = time.perf_counter()
        collect_split(path, env, EXPERTS.build(expert), Split(episodes=episodes, seed=0),
                      env.unwrapped.instruction, keep_failures=True, name="bench")
        minutes = (time.perf_counter() - start) / 60
        store = TrajectoryStore(path)
        frames = store.num_steps + store.num_episodes
        size = path.stat().st_size
        store.close()
    return {"demos_per_minute": episodes / minutes, "bytes_per_frame": size / frames,
            "raw_bytes_per_frame": float(np.prod(env.observation_space.shape)),
            "frames": frames}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("game", help="Procgen game name: maze, coinrun")
    parser.add_argument("--env-id", help="our Gymnasium id (default: the game's train env)")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=500, help="batched steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--procgen-mode", default="easy",
                        help="Procgen distribution_mode (easy: mazes of our default sizes)")
    parser.add_argument("--expert", default=None, help="expert name (default: the game's)")
    parser.add_argument("--expert-episodes", type=int, default=200)
    parser.add_argument("--no-expert", action="store_true", help="skip the expert figures")
    args = parser.parse_args()
    env_id = args.env_id or DEFAULT_IDS.get(args.game)
    if env_id is None:
        parser.error(f"no default env id for game '{args.game}'; pass --env-id")
    pin_to_one_core()

    timer = OursTimer(env_id, args.num_envs, args.steps)
    try:
        python: Path | None = procgen_python()
    except (subprocess.CalledProcessError, OSError) as exc:
        python = None
        print(f"procgen {args.game}: not measured: procgen2 could not be installed in {VENV}:"
              f" {exc}")
    # Alternate the two so that both see the same load on the machine.
    ours, theirs = [], []
    for _ in range(args.repeats):
        ours.append(timer.rate())
        if python is not None:
            theirs.append(procgen_rate(python, args.game, args.num_envs, args.steps,
                                       args.procgen_mode))
    print(f"{env_id}: {np.median(ours):,.0f} steps/s (batch {args.num_envs}, 64x64, one core;"
          f" repeats {', '.join(f'{r:,.0f}' for r in ours)})")
    if theirs:
        print(f"procgen {args.game} ({args.procgen_mode}): {np.median(theirs):,.0f} steps/s "
              f"(repeats {', '.join(f'{r:,.0f}' for r in theirs)})")
        print(f"ratio ours / procgen: {np.median(ours) / np.median(theirs):.2f}x")
    expert = args.expert or DEFAULT_EXPERTS.get(args.game)
    if expert and not args.no_expert:
        fig = expert_figures(env_id, expert, args.expert_episodes)
        print(f"expert {expert}: {fig['demos_per_minute']:,.0f} demos/min; store "
              f"{fig['bytes_per_frame']:,.0f} bytes/frame over {fig['frames']} frames "
              f"(raw {fig['raw_bytes_per_frame']:,.0f}, "
              f"{fig['raw_bytes_per_frame'] / fig['bytes_per_frame']:.1f}x smaller)")


if __name__ == "__main__":
    main()
