"""Pick Up Cup in pybullet: env throughput, rendering cost, expert success, 100-demo collection.

    .venv/bin/python bench/bench_pickup_cup.py [--steps 300] [--levels 200] [--no-collect]
    .venv/bin/python bench/bench_pickup_cup.py --recoveries [--levels 100]   # section 5 only

1. Env steps/s at 64x64 (uniform random keypoint actions, episodes of at most the variant's
   ``max_episode_steps`` actions, autoreset), all in one process, then over 2 worker
   processes: one env; the vector env
   (``PickUpCupVectorEnv``, what evaluation's ``make_vec`` builds) with ``num_envs``
   envs in this process (``num_workers=0``) and in 2 workers; Gymnasium's
   ``AsyncVectorEnv`` over 2 single envs for comparison. Target: 2 workers / 1 process
   >= 1.6x.
2. The cost of one step's parts: the frame (``Scene.render``) at 64, 128 and 256 pixels with
   the simple and the detailed arm meshes, the wrist camera's frame at 64 pixels, and the
   keypoint move (physics sub-steps and inverse kinematics, ``Arm.move``).
3. The scripted expert on ``--levels`` train and test levels (``reset(options={"level":
   ...})`` on levels 0.. and 100000..), each failure with its level and what happened.
4. ``arp collect`` of the paper-scale train split (100 demos) of
   ``configs/tasks/pickup_cup/data.yaml`` into a temporary folder.
5. The expert from perturbed states (issue 23; target >= 98%): on ``--levels`` train and test
   levels, every episode perturbed by one kind (missed grasp, stopped short, overshot, short
   descent), then the mix of ``configs/tasks/pickup_cup/data_recovery.yaml``; "perturbed" counts
   the episodes whose mistake was made.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time

os.environ.setdefault("TQDM_DISABLE", "1")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

import arp_lightning  # noqa: E402, F401  (registers the env ids)
from arp_lightning.expert import run_episode  # noqa: E402
from arp_lightning.registry import EXPERTS  # noqa: E402
from arp_lightning.stages.collect import Split, collect  # noqa: E402
from arp_lightning_plugins.envs.pickup_cup import load_variant  # noqa: E402
from arp_lightning_plugins.envs.pickup_cup.env import MAX_TRANSLATION, PickUpCupEnv  # noqa: E402
from arp_lightning_plugins.experts.pickup_cup_perturbations import KINDS  # noqa: E402

TRAIN, TEST = "arp/PickUpCup-train-v0", "arp/PickUpCup-test-v0"
CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs", "tasks", "pickup_cup")
CONFIG = os.path.join(CONFIGS, "data.yaml")
RECOVERY_CONFIG = os.path.join(CONFIGS, "data_recovery.yaml")


def random_actions(steps: int, num_envs: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, (steps, num_envs, 4)).astype(np.float32)


def single_env_rate(steps: int) -> float:
    env = gymnasium.make(TRAIN)
    env.reset(seed=0)
    actions = random_actions(steps, 1)[:, 0]
    start = time.perf_counter()
    for a in actions:
        *_, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def vector_rate(envs: gymnasium.vector.VectorEnv, steps: int) -> float:
    """Env steps per second (sub-env steps, autoresets included) over ``steps`` batched steps."""
    envs.reset(seed=0)
    actions = random_actions(steps, envs.num_envs)
    envs.step(actions[0])
    start = time.perf_counter()
    for a in actions[1:]:
        envs.step(a)
    rate = (steps - 1) * envs.num_envs / (time.perf_counter() - start)
    envs.close()
    return rate


def throughput(steps: int, num_envs: int) -> None:
    print(f"## throughput at 64x64 (random actions, {steps} steps per run)")
    one = single_env_rate(steps)
    print(f"single env, 1 process: {one:.1f} steps/s")
    pairs = {}
    for workers in (0, 2):
        vec = gymnasium.make_vec(TRAIN, num_envs=num_envs, num_workers=workers,
                                 vectorization_mode="vector_entry_point")
        pairs[workers] = vector_rate(vec, max(2, steps // num_envs))
        where = "1 process" if workers == 0 else f"{workers} worker processes"
        print(f"vector env, {num_envs} envs, {where}: {pairs[workers]:.1f} steps/s")
    two = gymnasium.make_vec(TRAIN, num_envs=2, num_workers=2,
                             vectorization_mode="vector_entry_point")
    ours_two = vector_rate(two, steps // 2)
    print(f"vector env, 2 envs, 2 worker processes: {ours_two:.1f} steps/s")
    async_env = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make(TRAIN)] * 2)
    theirs = vector_rate(async_env, steps // 2)
    print(f"gymnasium AsyncVectorEnv, 2 envs, 2 processes: {theirs:.1f} steps/s")
    print(f"ratio 2 workers / 1 process ({num_envs} envs): {pairs[2] / pairs[0]:.2f}x; "
          f"2 envs in 2 workers / single env: {ours_two / one:.2f}x")


def step_costs(repeats: int) -> None:
    print("## cost of one step's parts (ms, median)")
    for meshes in ("simple", "detailed"):
        for size in (64, 128, 256):
            variant = dataclasses.replace(load_variant("pickup_cup_train"), arm_meshes=meshes)
            env = PickUpCupEnv(variant, frame_size=size)
            env.reset(seed=0)
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                env._scene.render()
                times.append(time.perf_counter() - start)
            print(f"render {size}x{size}, {meshes} arm meshes: {1000 * np.median(times):.2f}")
            env.close()
    env = PickUpCupEnv()
    env.reset(seed=0)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        env._scene.render_wrist()
        times.append(time.perf_counter() - start)
    print(f"wrist camera 64x64, simple arm meshes: {1000 * np.median(times):.2f}")
    env.reset(seed=0)
    times = []
    for a in random_actions(repeats, 1)[:, 0]:
        arm = env._scene.arm
        start = time.perf_counter()
        arm.move(arm.gripper_position + MAX_TRANSLATION * a[:3], a[3] > 0)
        times.append(time.perf_counter() - start)
    print(f"keypoint move (physics and IK): {1000 * np.median(times):.2f}")
    env.close()


def expert_success(levels: int, spec: str | dict = "pickup_cup_script") -> None:
    print(f"## scripted expert {spec} on {levels} levels per env")
    expert = EXPERTS.build(spec)
    for env_id, first in ((TRAIN, 0), (TEST, 100000)):
        env = gymnasium.make(env_id)
        lengths, failures, perturbed = [], [], 0
        start = time.perf_counter()
        for level in range(first, first + levels):
            episode = run_episode(expert, env, options={"level": level}, record_frames=False)
            lengths.append(len(episode.actions))
            perturbed += expert.perturbation is not None and not expert.pending
            if not episode.success:
                game = env.unwrapped
                failures.append(f"level {level}: {len(episode.actions)} actions, terminated "
                                f"{episode.terminated}, {expert.perturbation}, target cup at "
                                f"{np.round(game.target_cup_position, 3).tolist()}, gripper at "
                                f"{np.round(game.gripper_position, 3).tolist()}")
        seconds = time.perf_counter() - start
        counts = {int(n): int(c) for n, c in zip(*np.unique(lengths, return_counts=True),
                                                strict=True)}
        print(f"{env_id}: success {levels - len(failures)}/{levels} "
              f"({(levels - len(failures)) / levels:.3f}); perturbed {perturbed}; actions per "
              f"episode {counts}; {seconds:.1f} s")
        for line in failures:
            print(f"  failure {line}")
        env.close()


def recoveries(levels: int) -> None:
    for kind in KINDS:
        expert_success(levels, {"name": "pickup_cup_script", "perturbed_fraction": 1.0,
                                "perturbations": [kind]})
    expert_success(levels, yaml.safe_load(open(RECOVERY_CONFIG))["expert"])


def collection() -> None:
    print("## arp collect, the 100-demo train split of configs/tasks/pickup_cup/data.yaml")
    config = yaml.safe_load(open(CONFIG))
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        collect(env=config["env"], expert=config["expert"], out_dir=out,
                splits={"train": Split(**config["splits"]["train"])},
                env_kwargs=config["env_kwargs"])
        seconds = time.perf_counter() - start
        size = os.path.getsize(os.path.join(out, "train.h5"))
    print(f"100 demos: {seconds:.1f} s, store {size / 1e6:.2f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="env steps per throughput run")
    parser.add_argument("--num-envs", type=int, default=8, help="vector env size")
    parser.add_argument("--levels", type=int, default=200, help="expert levels per env")
    parser.add_argument("--repeats", type=int, default=50, help="timings per step part")
    parser.add_argument("--no-collect", action="store_true", help="skip the collection")
    parser.add_argument("--recoveries", action="store_true",
                        help="only the expert from perturbed states (section 5)")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if args.recoveries:
        recoveries(args.levels)
    else:
        throughput(args.steps, args.num_envs)
        step_costs(args.repeats)
        expert_success(args.levels)
        if not args.no_collect:
            collection()
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
