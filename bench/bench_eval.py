"""Evaluation throughput: batched vector-env rollouts against one env at batch 1.

    .venv/bin/python bench/bench_eval.py [--ckpt run.ckpt] [--episodes 32]

The same policy plays the same levels twice: all envs stepped together in one vector env
with one policy call and one online-reward call per step (``arp evaluate``), and one env at
a time, one frame per call (the public code's way). Target: at least 5x episodes/s.
Without ``--ckpt`` the policy is an untrained ARP-DT on frozen mini-CLIP features (random
weights), whose cost per step equals a trained one's. Episodes are capped at
``--max-steps`` steps in both modes so that the batch-1 run stays short.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from arp_lightning.evaluation.evaluate import Deployment
from arp_lightning.evaluation.rollout import evaluation_levels, reward_model_from_label
from arp_lightning.models.arp_dt import ARPDecisionTransformer

ENV = "arp/MazeI-test-v0"
RANDOM_LABEL = {
    "encoder": {"name": "mini_clip", "checkpoint": None},
    "reward": {"name": "cosine", "scale": 100.0},
    "instruction": "Navigate a maze to collect the yellow cheese.",
    "reward_offset": 0.0,
    "return_scale": 100.0,
}


def untrained_policy() -> tuple[ARPDecisionTransformer, Deployment]:
    torch.manual_seed(0)
    policy = ARPDecisionTransformer(
        obs_encoder={"name": "frozen_features", "encoder": RANDOM_LABEL["encoder"]}
    ).eval()
    return policy, Deployment(reward_model_from_label(RANDOM_LABEL), RANDOM_LABEL, 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ckpt")
    parser.add_argument("--env", default=ENV)
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--max-steps", type=int, default=100)
    args = parser.parse_args()
    if args.ckpt:
        from arp_lightning.stages.evaluate import load_policy

        policy, data = load_policy(args.ckpt)
        deployment = Deployment.from_store(policy, data["train"], data["label"], 0.9)
    else:
        policy, deployment = untrained_policy()
    policy.hparams.sample_actions = False  # greedy, so both modes must play identically
    env_kwargs = {"max_episode_steps": args.max_steps}
    levels = evaluation_levels(args.env, args.episodes, 0, env_kwargs)
    timings, outcomes = {}, {}
    for name, batch in (("batched", args.episodes), ("batch_1", 1)):
        started = time.perf_counter()
        records = deployment.play(policy, args.env, levels, None, batch_size=batch,
                                  env_kwargs=env_kwargs)
        timings[name] = time.perf_counter() - started
        outcomes[name] = [(r.success, r.length) for r in records]
    steps = sum(length for _, length in outcomes["batched"])
    print(json.dumps({
        "env": args.env, "episodes": args.episodes, "max_steps": args.max_steps,
        "env_steps": steps, "threads": torch.get_num_threads(),
        "batched_episodes_per_s": args.episodes / timings["batched"],
        "batch_1_episodes_per_s": args.episodes / timings["batch_1"],
        "speedup": timings["batch_1"] / timings["batched"],
        "same_outcomes": outcomes["batched"] == outcomes["batch_1"],
    }, indent=2))


if __name__ == "__main__":
    main()
