"""The encoder issue's reward targets: reward maps on every shipped test env and retrieval.

    .venv/bin/python bench/bench_reward_map.py --levels 100            # the shipped mini-CLIP
    .venv/bin/python bench/bench_reward_map.py --levels 20 \
        --weights runs/pretrain/mini_clip/checkpoints/last.ckpt      # a run in progress
    .venv/bin/python bench/bench_reward_map.py --levels 30 --start_level 200000 \
        --agent_centred '{"width": 2, "weight": 0.5}'                 # a design, on dev levels

``--weights`` takes exported weights (.safetensors / .pt) or a pretraining Lightning
checkpoint (its ``encoder.model.*`` tensors and locating head are exported to a temporary
file first), so a run can be judged while it trains; ``--agent_centred`` measures the
encoder's agent-centred embedding (``mini_clip`` option), ``--start_level`` another level
range (design choices are made on the dev range 200000+, never on the reported levels).
Prints and writes (``--out``) the figures the issue targets: reward-map Spearman on
MazeI/II/III-test, goal-vs-distractor AUC on MazeII/III-test, progress Spearman along expert
episodes on CoinRun-test and CoinRunBluegem-test, and on Pick Up Cup (both regions) with the
lift (cup lifted against held) and target-vs-distractor AUC, held-out synthetic
image-to-text R@1 / R@5, and the hard-negative R@1 within scene groups (does the encoder
tell apart the same layout with the agent elsewhere?).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import gymnasium
import numpy as np
import torch

from arp_lightning.corpus import captioned_scene, scene_group
from arp_lightning.encoder import build_encoder
from arp_lightning.models.clip_pretrain import export_open_clip_weights, image_to_text_retrieval
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning.stages.reward_map import reward_map

GOLDEN_ENV, GOLDEN_LEVEL = "arp/MazeI-test-v0", 100000
MAZE_ENVS = ["arp/MazeI-test-v0", "arp/MazeII-test-v0", "arp/MazeIII-test-v0"]
COINRUN_ENVS = ["arp/CoinRun-test-v0", "arp/CoinRunBluegem-test-v0"]
PICKUP_ENVS = ["arp/PickUpCup-train-v0", "arp/PickUpCup-test-v0"]
DISTRACTOR_EXPERT = {"name": "pickup_cup_script", "cup": "distractor"}
TARGETS = {"spearman": {**dict.fromkeys(MAZE_ENVS, 0.6), **dict.fromkeys(COINRUN_ENVS, 0.5),
                        PICKUP_ENVS[1]: 0.5},
           "goal_vs_distractor_auc": dict.fromkeys(MAZE_ENVS[1:], 0.75)}


def weights_file(path: str, tmp: Path) -> str:
    """``path`` itself, or the encoder weights of a pretraining checkpoint exported to ``tmp``."""
    if not path.endswith(".ckpt"):
        return path
    state = torch.load(path, map_location="cpu", weights_only=True)["state_dict"]
    prefix = "encoder.model."
    model = build_encoder({"name": "mini_clip", "checkpoint": None}).model
    model.load_state_dict({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)})
    locator = None
    if "locator.weight" in state:
        locator = torch.nn.Linear(*state["locator.weight"].shape[::-1])
        locator.load_state_dict({k: state[f"locator.{k}"] for k in ("weight", "bias")})
    return str(export_open_clip_weights(model, tmp / "weights.safetensors", locator=locator))


@torch.no_grad()
def retrieval(encoder, scenes: int, seed: int = 1) -> dict[str, float]:
    """Held-out synthetic image-to-text R@1 / R@5 (the pretraining validation split)."""
    frames, texts = zip(*(captioned_scene(seed, i) for i in range(scenes)), strict=True)
    unit = torch.nn.functional.normalize
    image = unit(encoder.encode_images(torch.from_numpy(np.stack(frames))), dim=-1)
    text = unit(encoder.encode_text(list(texts)), dim=-1)
    return {f"R@{k}": float(image_to_text_retrieval(image, text, list(texts), k)) for k in (1, 5)}


@torch.no_grad()
def within_group_retrieval(encoder, groups: int, seed: int = 2) -> float:
    """Hard-negative R@1: the share of images whose own caption is the most similar of the
    captions of their scene group (same layout, the agent elsewhere; chance 1 / 4)."""
    unit = torch.nn.functional.normalize
    hits = []
    for g in range(groups):
        frames, texts = zip(*scene_group(seed, g), strict=True)
        image = unit(encoder.encode_images(torch.from_numpy(np.stack(frames))), dim=-1)
        sims = image @ unit(encoder.encode_text(list(texts)), dim=-1).T
        own = torch.tensor([texts.index(t) for t in texts])  # a repeated caption counts
        hits.append((sims.argmax(1) == own).float().mean())
    return float(torch.stack(hits).mean())


def golden_reward(encoder) -> float:
    """The reward of the first frame of one fixed test level (tests/test_shipped_mini_clip.py
    checks the shipped weights still give it)."""
    env = gymnasium.make(GOLDEN_ENV)
    frame, _ = env.reset(options={"level": GOLDEN_LEVEL})
    model = RewardModel(encoder, build_reward({"name": "cosine", "scale": 100.0}),
                        env.unwrapped.instruction)
    return float(model.rewards(frame[None])[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=None, help="default: the shipped mini-CLIP")
    parser.add_argument("--levels", type=int, default=100)
    parser.add_argument("--start_level", type=int, default=None,
                        help="default: each env's own levels (test: 100000+)")
    parser.add_argument("--agent_centred", type=json.loads, default=None,
                        help='the encoder\'s agent-centred embedding, e.g. {"width": 2, '
                             '"weight": 0.5}')
    parser.add_argument("--scenes", type=int, default=512)
    parser.add_argument("--out", default="runs/bench_reward_map")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        spec = {"name": "mini_clip"}
        if args.weights:
            spec["checkpoint"] = weights_file(args.weights, Path(tmp))
        if args.agent_centred:
            spec["agent_centred"] = args.agent_centred
        encoder = build_encoder(spec)
        figures = {"encoder_fingerprint": encoder.fingerprint, "encoder": spec,
                   "levels": args.levels, "start_level": args.start_level,
                   "golden_reward": golden_reward(encoder),
                   "retrieval": retrieval(encoder, args.scenes),
                   "within_group_R@1": within_group_retrieval(encoder, args.scenes // 4)}
        maps = reward_map(envs=MAZE_ENVS, levels=args.levels, encoder=spec,
                          start_level=args.start_level, out_dir=f"{args.out}/maze").figures
        maps |= reward_map(envs=COINRUN_ENVS, levels=args.levels, encoder=spec,
                           start_level=args.start_level, expert="coinrun_planner",
                           out_dir=f"{args.out}/coinrun").figures
        maps |= reward_map(envs=PICKUP_ENVS, levels=args.levels, encoder=spec,
                           start_level=args.start_level, expert="pickup_cup_script",
                           distractor_expert=DISTRACTOR_EXPERT,
                           out_dir=f"{args.out}/pickup_cup").figures
    figures["reward_map"] = {env: {k: m.get(k) for k in ("spearman", "goal_vs_distractor_auc",
                                                         "goal_frame_lift_share")}
                             for env, m in maps.items()}
    print(f"hard-negative R@1 within held-out scene groups of 4: "
          f"{figures['within_group_R@1']:.3f} (chance 0.25)")
    print(f"reward of {GOLDEN_ENV} level {GOLDEN_LEVEL}'s first frame: "
          f"{figures['golden_reward']:.6f}")
    print(f"retrieval on {args.scenes} held-out scenes: R@1 {figures['retrieval']['R@1']:.3f}, "
          f"R@5 {figures['retrieval']['R@5']:.3f} (target R@1 >= 0.40)")
    for metric, targets in TARGETS.items():
        for env, target in targets.items():
            value = figures["reward_map"][env][metric]
            verdict = "n/a" if value is None else ("met" if value >= target else "missed")
            shown = "n/a" if value is None else f"{value:.3f}"
            print(f"{env:<28} {metric:<24} {shown} (target >= {target}: {verdict})")
    for env in PICKUP_ENVS:
        m = figures["reward_map"][env]
        print(f"{env:<28} progress Spearman {m['spearman']:.3f}, lifted above held in "
              f"{m['goal_frame_lift_share']:.2f} of episodes, target-vs-distractor AUC "
              f"{m['goal_vs_distractor_auc']:.3f}")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "figures.json").write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
