"""What do Pick Up Cup agents do where they fail? Their gripper's path, episode by episode.

Issue 23 item 5 asks, where the test region is missed, what the agents do after a miss. For
each run folder given (``checkpoints/final.ckpt``, else ``last.ckpt``, of an RSSM, ARP-RSSM
or ARP-RSSM+), this plays ``--episodes`` levels of ``--env`` as ``arp evaluate`` does (the
same levels, the training store's env settings, the return quantile's target and online
reward), keeps the gripper's position and closing before every move and after the last, and
reports, in cm on the table (x: its depth, away from the robot; y: across):

- ``outcomes``: the share of episodes per ending (success, distractor lifted, target fallen,
  timed out);
- ``first_landing``: where the first move leaves the gripper from above the target cup,
  x / y: the mean (signed: negative x is short of the cup, toward the robot) and the RMS;
- ``reached_depth``: the share of episodes whose gripper ever comes within the cup's radius
  (3 cm) along x of the target cup's depth, and ``closest``: the median over episodes of
  the nearest the gripper comes to the cup across the table (xy);
- ``grasps``: closes per episode, and the share of closes within the cup's radius (xy) of
  the target cup and of the distractor (the policies' successful grasps close 0.5-3 cm off);
- ``furthest_x``: the median over episodes of the furthest depth the gripper reaches, beside
  the nearest cup depth the env's target region allows.

It is a report on finished runs (the test region included); design choices are made on the
training region's levels.

  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_after_miss.py \\
      runs/experiments/pickup_cup/learn/pickup_cup_recovery/rssm/seed_* --episodes 20
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium
import numpy as np
from bench_return_sensitivity import checkpoint_of

from arp_lightning.evaluation.evaluate import Deployment
from arp_lightning.evaluation.rollout import EpisodeRecord, evaluation_levels
from arp_lightning.stages.evaluate import load_policy
from arp_lightning_plugins.envs.pickup_cup.geometry import CUP_RADIUS
from arp_lightning_plugins.envs.pickup_cup.layout import region_x

NEAR_CM = 100.0 * CUP_RADIUS  # a close with the gripper over the cup's base can grasp it
KEPT = ("gripper_position", "gripper_closed")


def cups(env_id: str, levels: list[int], env_kwargs: dict) -> tuple[np.ndarray, np.ndarray,
                                                                       float]:
    """Per level the target cup's and the distractor's (x, y), NaN where there is none, and
    the nearest depth the env's target region lets a cup stand at."""
    env = gymnasium.make(env_id, **env_kwargs)
    target, distractor = [], []
    for level in levels:
        env.reset(options={"level": level})
        game = env.unwrapped
        target.append(game.target_cup_position[:2])
        other = game.distractor_position
        distractor.append(np.full(2, np.nan) if other is None else other[:2])
    near = region_x(env.unwrapped.variant.target.region)[0]
    env.close()
    return np.array(target), np.array(distractor), near


def episode_facts(record: EpisodeRecord, cup: np.ndarray, other: np.ndarray) -> dict:
    path = np.stack(record.info["gripper_position"])[:, :2] * 100.0
    closed = np.array(record.info["gripper_closed"], bool)
    cup, other = cup * 100.0, other * 100.0
    closes = np.flatnonzero(closed[1:] & ~closed[:-1]) + 1  # where a move closed the fingers
    at_close = path[closes]
    return {
        "outcome": record.outcome,
        "first_landing": path[1] - cup,
        "reached_depth": bool(np.any(np.abs(path[:, 0] - cup[0]) <= NEAR_CM)),
        "closest": float(np.min(np.linalg.norm(path - cup, axis=1))),
        "closes": len(closes),
        "closes_at_target": int(np.sum(np.linalg.norm(at_close - cup, axis=1) <= NEAR_CM)),
        "closes_at_distractor": int(np.sum(np.linalg.norm(at_close - other, axis=1) <= NEAR_CM)),
        "furthest_x": float(path[:, 0].max()),
    }


def summary(facts: list[dict], near_x: float) -> dict:
    landing = np.stack([f["first_landing"] for f in facts])
    closes = sum(f["closes"] for f in facts)
    outcomes = [f["outcome"] for f in facts]
    return {
        "episodes": len(facts),
        "outcomes": {name: round(outcomes.count(name) / len(facts), 3)
                     for name in sorted(set(outcomes))},
        "first_landing": {"mean": np.round(landing.mean(0), 1).tolist(),
                          "rms": np.round(np.sqrt((landing ** 2).mean(0)), 1).tolist()},
        "reached_depth": round(float(np.mean([f["reached_depth"] for f in facts])), 3),
        "closest": round(float(np.median([f["closest"] for f in facts])), 1),
        "grasps": {"per_episode": round(closes / len(facts), 2),
                   **{f"at_{cup}": round(sum(f[f"closes_at_{cup}"] for f in facts)
                                         / max(closes, 1), 3) for cup in ("target", "distractor")}},
        "furthest_x": round(float(np.median([f["furthest_x"] for f in facts])), 1),
        "region_near_x": round(100.0 * near_x, 1),
    }


def after_miss(run: Path, env_id: str, episodes: int, quantile: float, seed: int) -> dict:
    checkpoint = checkpoint_of(run)
    policy, data = load_policy(str(checkpoint))
    deployment = Deployment.from_store(policy, data["train"], data["label"], quantile)
    env_kwargs = deployment.env_kwargs
    levels = evaluation_levels(env_id, episodes, seed, env_kwargs)
    records = deployment.play(policy, env_id, levels, None, keep_info=KEPT, seed=seed,
                              env_kwargs=env_kwargs)
    target, distractor, near_x = cups(env_id, levels, env_kwargs)
    facts = [episode_facts(r, t, d) for r, t, d in zip(records, target, distractor, strict=True)]
    return {"run": str(run), "checkpoint": str(checkpoint), "env": env_id,
            **summary(facts, near_x)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--env", default="arp/PickUpCup-test-v0")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--quantile", type=float, default=0.5,
                        help="the target return's quantile (the experiment's: 0.5)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for run in args.runs:
        print(json.dumps(after_miss(run, args.env, args.episodes, args.quantile, args.seed)),
              flush=True)


if __name__ == "__main__":
    main()
