"""Labelling throughput: ``arp label``'s reward path against its encoder and a naive loop.

    .venv/bin/python bench/bench_label.py --mini-frames 2048 --vit-frames 64
    .venv/bin/python bench/bench_label.py --mini-frames 0 --vit-frames 0 --stage-frames 4096

For each encoder (the mini-CLIP and ViT-B-16, random weights: speed does not depend on them)
three timings over the same asset-drawn frames, in frames per second:

- label: :func:`arp_lightning.stages.label.compute_rewards` on a store (HDF5 reads, batched
  preprocessing, encoder forward, cosine reward), the work of ``arp label``;
- forward: the encoder's forward pass alone on preloaded, preprocessed tensors at the same
  batch size (the ceiling; target label >= 0.8x forward);
- naive: one frame at a time through PIL and open_clip's preprocessing transform, as the
  public code labels (target label >= 10x naive).

With ``--stage-frames``, also the whole stage: :func:`arp_lightning.stages.label.label` on a
store of that many frames with the mini-CLIP features cached (rewards, returns, features
and writing them: side files since issue 24, in-place writes before). Run it with
``PYTHONPATH`` on an export of an older commit to compare the two (bench/RESULTS.md).
The stage is also split, under cProfile, into the encoder's forward pass and the rest (store
reads, preprocessing, rewards, writing): the rest as a fraction of the encoder pass is what
the storage code costs, and it moves far less with the machine's load than frames/s do.

Each timing is the best of ``--repeats`` rounds (the machine may be shared).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np
import open_clip
import torch
from gymnasium import spaces
from PIL import Image
from tqdm import tqdm

import arp_lightning
from arp_lightning.corpus import captioned_scene
from arp_lightning.encoder import build_encoder
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning.stages.label import compute_rewards
from arp_lightning.store import StoreWriter, TrajectoryStore

INSTRUCTION = "Navigate a maze to collect the yellow cheese."
EPISODE = 64


def write_store(path: Path, frames: int) -> None:
    """A store of asset-drawn 64x64 scenes in episodes of ``EPISODE`` steps."""
    scenes = np.stack([captioned_scene(0, i)[0] for i in range(frames + frames // EPISODE)])
    with StoreWriter(path, env_id="bench", instruction=INSTRUCTION,
                     action_space=spaces.Discrete(15), frame_shape=(64, 64, 3)) as writer:
        for e, a in enumerate(range(0, frames, EPISODE)):
            n = min(EPISODE, frames - a)
            writer.add_episode(scenes[a + e : a + e + n + 1], np.zeros(n, np.int64),
                               np.zeros(n, np.float32), True, False, True, e)


def best_of(repeats: int, fn) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_encoder(spec: dict, frames: int, repeats: int, tmp: Path) -> dict[str, float]:
    store_path = tmp / f"{spec.get('model', spec['name'])}.h5"
    write_store(store_path, frames)
    store = TrajectoryStore(store_path)
    encoder = build_encoder(spec)
    reward = build_reward("cosine")
    model = RewardModel(encoder, reward, INSTRUCTION)
    model.target_embedding  # noqa: B018  (embed the instruction once, outside the timings)
    batch = encoder.batch_size
    quiet = tqdm(disable=True)

    def label() -> None:
        compute_rewards(store, model, encoder, batch, quiet)

    pixels = [encoder.preprocess(f) for _, f in store.iter_frames(batch)]

    @torch.no_grad()
    def forward() -> None:
        for x in pixels:
            encoder.forward_pixels(x)

    _, _, pil_preprocess = open_clip.create_model_and_transforms(
        encoder.model_name, pretrained=None)
    raw = store.read("frames")
    text = model.target_embedding

    @torch.no_grad()
    def naive() -> None:
        for frame in raw:
            x = pil_preprocess(Image.fromarray(frame))[None]
            emb = encoder.model.encode_image(x)
            reward(emb, text)

    label()  # warm-up
    fps = {}
    for name, fn in (("label", label), ("forward", forward), ("naive", naive)):
        fps[name] = len(raw) / best_of(repeats, fn)
    return fps


def encoder_share(fn) -> tuple[float, float]:
    """``fn()`` under cProfile: (its seconds, the seconds inside open_clip's ``encode_image``)."""
    profile = cProfile.Profile()
    began = time.perf_counter()
    profile.runcall(fn)
    wall = time.perf_counter() - began
    stats = pstats.Stats(profile).stats  # (file, line, name) -> (cc, nc, tottime, cumtime, ..)
    encoder = sum(v[3] for (file, _, name), v in stats.items()
                  if name == "encode_image" and file.endswith("open_clip/model.py"))
    return wall, encoder


def bench_stage(frames: int, repeats: int, tmp: Path) -> tuple[float, float]:
    """Frames per second of ``arp label`` with features on a store of ``frames`` frames, and
    the least time outside the encoder pass as a fraction of the encoder pass's."""
    from arp_lightning.stages.label import label
    from arp_lightning.stages.label_caches import Caches

    path = tmp / "stage.h5"
    write_store(path, frames)
    spec = {"name": "mini_clip", "checkpoint": None, "batch_size": 256}

    def run() -> None:
        label([str(path)], encoder=spec, caches=Caches(features="mini_clip"), force=True)

    run()  # warm-up
    fps = frames / best_of(repeats, run)
    splits = [encoder_share(run) for _ in range(repeats)]
    return fps, min((wall - encoder) / encoder for wall, encoder in splits)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mini-frames", type=int, default=2048)
    parser.add_argument("--vit-frames", type=int, default=64)
    parser.add_argument("--vit-batch-size", type=int, default=32)
    parser.add_argument("--stage-frames", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"torch threads: {torch.get_num_threads()}; arp_lightning from "
          f"{Path(arp_lightning.__file__).parent}")
    specs = [
        ({"name": "mini_clip", "checkpoint": None, "batch_size": 256}, args.mini_frames),
        ({"name": "open_clip", "model": "ViT-B-16", "pretrained": None,
          "batch_size": args.vit_batch_size}, args.vit_frames),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for spec, frames in specs:
            if frames <= 0:
                continue
            fps = bench_encoder(spec, frames, args.repeats, Path(tmp))
            name = spec.get("model", spec["name"])
            print(f"{name} ({frames} frames, batch {spec['batch_size']}): "
                  f"label {fps['label']:.1f} frames/s, forward {fps['forward']:.1f}, "
                  f"naive {fps['naive']:.1f}; label/forward {fps['label'] / fps['forward']:.2f}x "
                  f"(target >= 0.8), label/naive {fps['label'] / fps['naive']:.1f}x "
                  f"(target >= 10)", flush=True)
        if args.stage_frames > 0:
            fps, rest = bench_stage(args.stage_frames, args.repeats, Path(tmp))
            print(f"arp label with features, {args.stage_frames} frames: {fps:.1f} frames/s; "
                  f"outside the encoder pass: {rest:.3f} of its time", flush=True)


if __name__ == "__main__":
    main()
