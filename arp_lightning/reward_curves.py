"""Seeing the reward: curves along episodes (paper Fig. 1b, appendix C) and a quality number.

The quality number is the Spearman rank correlation, per successful episode, between the
reward r_t and minus the steps left to the goal, -(T - t), averaged over episodes: 1 means
the reward rises exactly as the agent nears the goal. Beside it, the lift before the goal
says where the reward moves: r_{T-k} minus its episode's mean reward, for the last steps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchmetrics.functional import spearman_corrcoef

from arp_lightning.atomic import save_figure_atomic, write_json_atomic
from arp_lightning.store import TrajectoryStore


def episode_spearman(rewards: np.ndarray) -> float:
    """Spearman correlation of one episode's rewards with -(steps left to the goal)."""
    r = torch.as_tensor(rewards, dtype=torch.float32)
    if len(r) < 3 or bool((r == r[0]).all()):
        return float("nan")
    progress = -torch.arange(len(r), 0, -1, dtype=torch.float32)  # -(T - t) for t = 0..T-1
    return float(spearman_corrcoef(r, progress))


def lift_before_goal(episodes: list[np.ndarray], steps: int) -> list[float]:
    """Mean over episodes of r_{T-k} - mean(r), k = 1..steps (k = 1: the last step's reward,
    on the frame from which the goal is reached); episodes shorter than k are left out."""
    lift = []
    for k in range(1, steps + 1):
        values = [r[-k] - r.mean() for r in episodes if len(r) >= k]
        lift.append(float(np.mean(values)) if values else float("nan"))
    return lift


def reward_quality(store: TrajectoryStore, label: str, lift_steps: int = 10) -> dict[str, Any]:
    """Over the store's successful episodes: the mean per-episode Spearman correlation and
    the reward's lift over the last ``lift_steps`` steps (:func:`lift_before_goal`)."""
    rewards = store.read(f"labels/{label}/reward")
    episodes = [rewards[store.episode_slice(e)] for e in range(store.num_episodes)
                if store.success[e]]
    valid = [v for v in map(episode_spearman, episodes) if not np.isnan(v)]
    return {
        "env_id": store.env_id,
        "episodes": len(valid),
        "spearman": float(np.mean(valid)) if valid else float("nan"),
        "lift_before_goal": lift_before_goal(episodes, lift_steps),
    }


def reward_curve_figure(store: TrajectoryStore, label: str, episodes: int):
    """Reward r_t against step t for the first ``episodes`` episodes of a store."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    for e in range(min(episodes, store.num_episodes)):
        r = store.read(f"labels/{label}/reward", episode=e)
        outcome = "success" if store.success[e] else "failure"
        ax.plot(np.arange(len(r)), r, label=f"level {store.level_seeds[e]} ({outcome})")
    ax.set_xlabel("step t")
    ax.set_ylabel("reward r_t")
    ax.set_title(f"{store.env_id}: labels/{label}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_reward_report(
    stores: list[TrajectoryStore], label: str, report_dir: str | Path, episodes: int = 3
) -> dict[str, dict[str, Any]]:
    """PNG reward curves, the same figures in TensorBoard, and ``reward_quality.json``."""
    from torch.utils.tensorboard import SummaryWriter

    out = Path(report_dir)
    out.mkdir(parents=True, exist_ok=True)
    quality = {}
    with SummaryWriter(str(out / "tensorboard")) as writer:
        for store in stores:
            stem = Path(store.path).stem
            fig = reward_curve_figure(store, label, episodes)
            writer.add_figure(f"reward_curves/{stem}", fig, close=False)
            save_figure_atomic(fig, out / f"reward_curves_{stem}.png")
            quality[str(store.path)] = q = reward_quality(store, label)
            writer.add_scalar(f"reward_quality/{stem}", q["spearman"])
            last = ", ".join(f"{v:+.3f}" for v in q["lift_before_goal"][:3])
            print(f"arp label: {store.path} ({q['env_id']}): reward-quality Spearman "
                  f"{q['spearman']:.3f} over {q['episodes']} successful episodes; reward over "
                  f"its episode mean on the last 3 steps: {last}")
    write_json_atomic(out / "reward_quality.json", quality)
    return quality
