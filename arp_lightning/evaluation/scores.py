"""Scores of a policy on train and test envs: success rate, expert-normalized score, length,
goal misgeneralization.

The expert-normalized score is the agent's success rate divided by the expert's success
rate on the same levels (paper, section 4.1). The goal-misgeneralization rate is the
fraction of episodes that pursued the training goal instead of the true one: they reached
the place the variant declares (``misgeneralization`` in its YAML) without success; NaN
for an env that declares none. The expert's rollouts on a set of levels are
measured once and cached on disk with their final frames, which are also the goal images
of the goal-conditioned baselines ("the last frame of a demonstration of the same level").
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from torchmetrics import MeanMetric

from arp_lightning.atomic import atomic_path
from arp_lightning.evaluation.rollout import EpisodeRecord
from arp_lightning.expert import run_episode
from arp_lightning.fingerprint import fingerprint
from arp_lightning.registry import EXPERTS


@dataclass(frozen=True)
class ExpertReference:
    """The expert's outcome on each level, and each level's goal frame (its last frame)."""

    success: np.ndarray
    goal_frames: np.ndarray

    @property
    def success_rate(self) -> float:
        return float(self.success.mean())


def expert_reference(
    env_id: str,
    levels: Sequence[int],
    expert: str | Mapping[str, Any],
    cache_dir: str | os.PathLike | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> ExpertReference:
    """Run the expert once per level (``reset(options={"level": ...})``), cached by inputs."""
    path = None
    if cache_dir is not None:
        key = fingerprint([env_id, [int(x) for x in levels], expert, dict(env_kwargs or {})])
        path = Path(cache_dir) / f"expert_{key}.npz"
        if path.exists():
            cached = np.load(path)
            return ExpertReference(cached["success"], cached["goal_frames"])
    policy = EXPERTS.build(expert)
    env = gymnasium.make(env_id, **dict(env_kwargs or {}))
    try:
        episodes = [run_episode(policy, env, options={"level": int(lv)}) for lv in levels]
    finally:
        env.close()
    ref = ExpertReference(
        np.array([e.success for e in episodes]), np.stack([e.frames[-1] for e in episodes])
    )
    if path is not None:
        with atomic_path(path, per_process=True) as partial, open(partial, "wb") as out:
            np.savez_compressed(out, success=ref.success, goal_frames=ref.goal_frames)
    return ref


def expert_normalized_score(success_rate: float, expert_success_rate: float) -> float:
    """Agent success / expert success on the same levels (NaN if the expert never succeeds)."""
    return success_rate / expert_success_rate if expert_success_rate > 0 else float("nan")


def aggregate(records: Sequence[EpisodeRecord], device: torch.device | str = "cpu",
              outcomes: Sequence[str] = ()) -> dict:
    """Success rate, mean episode length, goal-misgeneralization rate (NaN where the env
    declares none) and the share of episodes that ended in each of ``outcomes`` (the env's
    ``outcomes``: ``outcome/<name>``), reduced across ranks by torchmetrics."""
    success, length = MeanMetric().to(device), MeanMetric().to(device)
    misgeneralized = MeanMetric(nan_strategy="ignore").to(device)
    success.update(torch.tensor([float(r.success) for r in records], device=device))
    length.update(torch.tensor([float(r.length) for r in records], device=device))
    misgeneralized.update(torch.tensor(
        [math.nan if r.misgeneralized is None else float(r.misgeneralized) for r in records],
        device=device))
    shares = {}
    for name in outcomes:
        share = MeanMetric().to(device)
        share.update(torch.tensor([float(r.outcome == name) for r in records], device=device))
        shares[f"outcome/{name}"] = float(share.compute())
    return {"success_rate": float(success.compute()), "episode_length": float(length.compute()),
            "goal_misgeneralization": float(misgeneralized.compute()), **shares}


def reward_curves_figure(records: Sequence[EpisodeRecord], title: str):
    """Online reward r_t and conditioning return R_t along the recorded episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5), dpi=100, sharex=True)
    for r in records:
        label = f"level {r.level} ({'success' if r.success else 'failure'})"
        if r.rewards:
            top.plot(r.rewards, label=label)
        bottom.plot(r.returns, label=label)
    top.set_ylabel("online reward r_t")
    bottom.set_ylabel("return R_t")
    bottom.set_xlabel("step t")
    top.set_title(title, fontsize=9)
    top.legend(fontsize=7)
    fig.tight_layout()
    return fig


def gif_bytes(frames: Sequence[np.ndarray], fps: int = 8) -> bytes:
    """An animated GIF of uint8 RGB frames."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
    return buffer.getvalue()


def log_video(writer: Any, tag: str, frames: Sequence[np.ndarray], step: int) -> None:
    """A rollout video in TensorBoard's image tab (an animated GIF summary, what
    ``add_video`` writes, without its moviepy dependency)."""
    from tensorboard.compat.proto.summary_pb2 import Summary

    h, w = frames[0].shape[:2]
    image = Summary.Image(height=h, width=w, colorspace=3, encoded_image_string=gif_bytes(frames))
    writer._get_file_writer().add_summary(Summary(value=[Summary.Value(tag=tag, image=image)]),
                                          step)


def log_rollouts(writer: Any, env_name: str, records: Sequence[EpisodeRecord], step: int) -> None:
    """Videos and reward curves of the recorded episodes of one env."""
    recorded = [r for r in records if r.frames]
    for i, r in enumerate(recorded):
        log_video(writer, f"rollout/{env_name}/video_{i}", r.frames, step)
    if recorded:
        writer.add_figure(f"rollout/{env_name}/reward_curves",
                          reward_curves_figure(recorded, env_name), step)


def log_scalars(writer: Any, metrics: Mapping[str, float | None],
                step: int = 0) -> dict[str, float]:
    """``metrics`` as scalars, leaving out None and NaN ones (nothing to measure); returns
    those it wrote."""
    kept = {k: float(v) for k, v in metrics.items()
            if v is not None and not math.isnan(float(v))}
    for tag, value in kept.items():
        writer.add_scalar(tag, value, step)
    return kept


def log_hparams(writer: Any, hparams: Mapping[str, Any], metrics: Mapping[str, float],
                step: int = 0) -> None:
    """``metrics`` as scalars (:func:`log_scalars`) and ``hparams`` as the run's HParams-tab
    session with them as its metrics."""
    from torch.utils.tensorboard.summary import hparams as hparams_summary

    kept = log_scalars(writer, metrics, step)
    values = {k: v if isinstance(v, int | float | str | bool) else json.dumps(v)
              for k, v in hparams.items()}
    file_writer = writer._get_file_writer()
    for summary in hparams_summary(values, kept):
        file_writer.add_summary(summary)
