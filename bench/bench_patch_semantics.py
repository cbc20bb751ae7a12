"""The patch-semantics probe: does the patch that shows an object match the object's name?

    .venv/bin/python bench/bench_patch_semantics.py --levels 100        # the shipped mini-CLIP
    .venv/bin/python bench/bench_patch_semantics.py --levels 20 \
        --weights runs/pretrain/mini_clip_v4/mini_clip.safetensors --start_level 200000

Each last-block patch token of the mini-CLIP's vision tower, through the tower's own head
(:func:`arp_lightning.grounding.patch_embeddings`), is a joint-space embedding. For every
object in view of a frame (the goal and each distractor, located by
:func:`object_pixels.object_pixels`, bench/object_pixels.py), the 8 x 8 patches are ranked by the
cosine of their embedding with the text embedding of the object's name ("a yellow cheese",
"a red diagonal line"), and the rank of the patch holding the object's centre pixel is kept
(0: the most similar of 64). Frames: each level's first frame and up to
``--episode_frames`` frames along the expert's episode in which an object is in view
(CoinRun's goal is only in view near its end), evenly spaced. Prints, per env and object
name, the mean rank and the share of frames with the object's patch in the top 5 (target:
>= 60% for every object), and writes them to ``--out``.

``--start_level`` defaults to each env's own first level (100000 on test envs, as ``arp
reward-map`` uses them); the levels for design choices are 200000-200999.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import gymnasium
import numpy as np
import torch
import torch.nn.functional as F
from object_pixels import ObjectPixel, input_patch, object_pixels

from arp_lightning.encoder import Encoder, EncoderError, build_encoder
from arp_lightning.expert import Expert
from arp_lightning.grounding import patch_embeddings
from arp_lightning.registry import EXPERTS

ENV_EXPERTS = {"arp/MazeI-test-v0": "maze_bfs", "arp/MazeII-test-v0": "maze_bfs",
               "arp/MazeIII-test-v0": "maze_bfs", "arp/CoinRun-test-v0": "coinrun_planner",
               "arp/CoinRunBluegem-test-v0": "coinrun_planner",
               "arp/PickUpCup-test-v0": "pickup_cup_script"}
TOP_K = 5
TARGET = 0.6

View = tuple[np.ndarray, list[ObjectPixel]]


def evenly(items: list, count: int) -> list:
    """Up to ``count`` of ``items``, evenly spaced, the first and the last among them."""
    if len(items) <= count:
        return items
    return [items[i] for i in np.linspace(0, len(items) - 1, count).round().astype(int)]


def level_views(env: gymnasium.Env, expert: Expert, level: int, episode_frames: int
                ) -> list[View]:
    """The level's first frame and up to ``episode_frames`` later frames of the expert's
    episode with an object in view, each with the objects in view."""
    frame, _ = env.reset(options={"level": level})
    expert.reset(env)
    first, later, done = (frame, object_pixels(env)), [], False
    while not done:
        frame, _, terminated, truncated, _ = env.step(expert.act(env))
        done = terminated or truncated
        if objects := object_pixels(env):
            later.append((frame, objects))
    return [first, *evenly(later, episode_frames)]


@torch.no_grad()
def unit_patch_embeddings(encoder: Encoder, frames: np.ndarray) -> torch.Tensor:
    """Unit joint-space patch embeddings float32 [B, h, w, D] of uint8 frames [B, H, W, 3]."""
    tokens = encoder.encode_patch_tokens(frames)
    return F.normalize(patch_embeddings(encoder.model.visual, tokens), dim=-1)


@torch.no_grad()
def object_ranks(encoder: Encoder, views: list[View]) -> tuple[dict[str, list[int]], int]:
    """Per object name, the rank (0: first) of its centre's patch among a frame's patches by
    cosine with the name's text embedding, over every view it is in (cropped away: left out);
    and the number of patches of a frame."""
    frames = np.stack([frame for frame, _ in views])
    patches = unit_patch_embeddings(encoder, frames)
    grid = tuple(patches.shape[1:3])
    names = sorted({o.name for _, objects in views for o in objects})
    if not names:
        return {}, grid[0] * grid[1]
    texts = dict(zip(names, F.normalize(encoder.encode_text(names), dim=-1), strict=True))
    ranks: dict[str, list[int]] = defaultdict(list)
    for i, (frame, objects) in enumerate(views):
        for obj in objects:
            cell = input_patch(obj.pixel, frame.shape[:2], encoder.image_size, grid)
            if cell is None:
                continue
            sims = patches[i] @ texts[obj.name]  # [h, w]
            ranks[obj.name].append(int((sims > sims[cell]).sum()))
    return ranks, grid[0] * grid[1]


def env_figures(encoder: Encoder, env_id: str, levels: int, start_level: int | None,
                episode_frames: int) -> dict:
    """The levels of ``env_id`` and per object name: frames, mean rank, top-5 share and
    whether the target is met."""
    env = gymnasium.make(env_id)
    expert = EXPERTS.build(ENV_EXPERTS[env_id])
    first = env.unwrapped.variant.start_level if start_level is None else start_level
    views = [view for level in range(first, first + levels)
             for view in level_views(env, expert, level, episode_frames)]
    goals = {o.name: o.goal for _, objects in views for o in objects}
    env.close()
    ranks, patches = object_ranks(encoder, views)
    objects = {}
    for name, kept in sorted(ranks.items()):
        share = float(np.mean(np.array(kept) < TOP_K))
        objects[name] = {"goal": goals[name], "frames": len(kept), "patches": patches,
                         "mean_rank": float(np.mean(kept)), "top5_share": share,
                         "target_met": share >= TARGET}
    return {"levels": [first, first + levels - 1], "objects": objects}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default=None,
                        help="exported mini-CLIP weights (.safetensors); default: the shipped")
    parser.add_argument("--levels", type=int, default=100)
    parser.add_argument("--start_level", type=int, default=None,
                        help="default: each env's own first level (test envs: 100000); the "
                             "levels for design choices are 200000-200999")
    parser.add_argument("--episode_frames", type=int, default=4,
                        help="frames along the expert's episode per level, besides the first")
    parser.add_argument("--envs", nargs="+", default=list(ENV_EXPERTS), choices=ENV_EXPERTS)
    parser.add_argument("--out", default="runs/bench_patch_semantics.json")
    args = parser.parse_args()
    if args.levels < 1 or args.episode_frames < 0:
        parser.error("--levels must be at least 1 and --episode_frames at least 0")
    spec = {"name": "mini_clip", **({"checkpoint": args.weights} if args.weights else {})}
    try:
        encoder = build_encoder(spec)
    except EncoderError as exc:
        raise SystemExit(f"bench_patch_semantics: {exc}") from None
    results = {"encoder_fingerprint": encoder.fingerprint, "weights": args.weights or "shipped",
               "levels": args.levels, "start_level": args.start_level,
               "episode_frames": args.episode_frames, "target_top5_share": TARGET,
               "envs": {}}
    for env_id in args.envs:
        figures = env_figures(encoder, env_id, args.levels, args.start_level,
                              args.episode_frames)
        results["envs"][env_id] = figures
        if not figures["objects"]:
            print(f"{env_id:<28} no object in view in any frame")
        for name, f in figures["objects"].items():
            role = "goal" if f["goal"] else "distractor"
            verdict = "met" if f["target_met"] else "missed"
            print(f"{env_id:<28} {name + f' ({role})':<36} mean rank {f['mean_rank']:5.1f} "
                  f"of {f['patches']}, top-5 {f['top5_share']:.2f} over {f['frames']:>3} "
                  f"frames (target >= {TARGET:.2f}: {verdict})")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
