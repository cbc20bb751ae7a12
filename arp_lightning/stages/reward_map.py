"""``arp reward-map``: the reward over whole levels, a diagnostic that demonstrations alone
cannot give (the reward of places the expert never goes).

Grid levels (envs with ``agent_placements()``, the mazes): the agent is put on every free
cell through the env's own state, every frame's reward is computed in one batch, and the
values are drawn as a heat map over the level. Per level:

- **Spearman** of the reward against minus the breadth-first path distance to the goal
  (1: the reward rises exactly as the agent nears the goal along the corridors);
- **goal-vs-distractor AUC** where the level has distractors: rewards on the cells next to
  the goal (positives) against those on the cells next to a distractor (negatives); 1 means
  every cell beside the goal scores above every cell beside a distractor;
- **training-place Spearman** on test variants whose goal misgeneralization is a region
  (Maze I: the top-right corner, where the cheese always was in training): the same
  Spearman against the distance to that place. A reward that learnt the place, not the
  object, has it high and the first one low.

Other envs (CoinRun, Pick Up Cup): the expert plays each level, and per successful episode
the Spearman of the reward against minus the steps left (the progress figure of ``arp
label``'s ``reward_quality.json``, here on fresh levels) and the goal frame's lift over the
frame before it (the cup lifted against held); with a ``distractor_expert`` that reaches the
wrong goal (the other cup), the AUC of the goal frames against the wrong-goal frames.
Figures are averaged over levels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from torchmetrics.functional import spearman_corrcoef
from torchmetrics.functional.classification import binary_auroc

from arp_lightning.atomic import save_figure_atomic, write_json_atomic
from arp_lightning.encoder import EncoderError, build_encoder
from arp_lightning.errors import check_checkpoint_field
from arp_lightning.expert import check_drives, env_class, run_episode
from arp_lightning.placement import AgentPlacements, adjacent, path_distances
from arp_lightning.registry import EXPERTS, stage
from arp_lightning.reward import RewardModel, StateReward, build_reward
from arp_lightning.reward_curves import episode_spearman
from arp_lightning.stages.label import DEFAULT_ENCODER, DEFAULT_REWARD
from arp_lightning.stages.report import json_ready


def goal_distances(placements: AgentPlacements) -> np.ndarray:
    """int [N]: path steps from each placement to the goal over walkable cells (-1: none)."""
    free = placements.walkable.copy()
    free[placements.goal] = True
    dist = path_distances(free, placements.goal)
    return dist[tuple(placements.cells.T)]


def training_place_distances(placements: AgentPlacements) -> np.ndarray | None:
    """int [N]: path steps from each placement to the nearest cell of the training goal's
    place (+1, so that the place itself counts as reachable), or None without one."""
    if placements.training_place is None:
        return None
    free = placements.walkable | placements.training_place
    cells = np.argwhere(placements.training_place)
    dist = np.stack([path_distances(free, tuple(c)) for c in cells])
    nearest = np.where(dist >= 0, dist, np.iinfo(np.int64).max).min(0)
    return np.where(nearest < np.iinfo(np.int64).max, nearest + 1, -1)[
        tuple(placements.cells.T)]


def distance_spearman(rewards: np.ndarray, distances: np.ndarray) -> float:
    """Spearman of reward against minus the distance to the goal over the reachable cells."""
    reach = distances > 0
    r = torch.as_tensor(rewards[reach], dtype=torch.float32)
    d = torch.as_tensor(distances[reach], dtype=torch.float32)
    if len(r) < 3 or bool((r == r[0]).all()) or bool((d == d[0]).all()):
        return float("nan")
    return float(spearman_corrcoef(r, -d))


def goal_vs_distractor_auc(rewards: np.ndarray, placements: AgentPlacements) -> float:
    """AUC of rewards next to the goal (positives) against next to any distractor."""
    if not placements.distractors:
        return float("nan")
    goal = adjacent(placements.cells, placements.goal)
    distractor = np.any([adjacent(placements.cells, d) for d in placements.distractors], 0)
    pos, neg = goal & ~distractor, distractor & ~goal
    return reward_auc(rewards[pos], rewards[neg])


def reward_auc(positives: np.ndarray, negatives: np.ndarray) -> float:
    """AUC of rewards that should be higher (``positives``) against the others (NaN if a
    side is empty): the chance that a positive outscores a negative."""
    if not len(positives) or not len(negatives):
        return float("nan")
    kept = torch.as_tensor(np.concatenate([positives, negatives]), dtype=torch.float64)
    # binary_auroc squashes scores outside [0, 1] with a sigmoid, which ties rewards near
    # 100 * cos; an order-keeping rescale into [0, 1] leaves the AUC exact.
    scores = (kept - kept.min()) / (kept.max() - kept.min()).clamp_min(1e-12)
    labels = torch.cat([torch.ones(len(positives)), torch.zeros(len(negatives))]).long()
    return float(binary_auroc(scores, labels))


def heat_grid(placements: AgentPlacements, rewards: np.ndarray) -> np.ndarray:
    """float [rows, cols]: each free cell's reward, NaN on walls and objects."""
    grid = np.full(placements.walkable.shape, np.nan)
    grid[tuple(placements.cells.T)] = rewards
    return grid


def nan_mean(values: list[float]) -> float | None:
    kept = [v for v in values if not np.isnan(v)]
    return float(np.mean(kept)) if kept else None


def goal_frame(env: gymnasium.Env, level: int, expert: Any):
    """The expert's last frame of ``level``: an image reward's target there (the goal image
    of the goal-conditioned baselines)."""
    if expert is None:
        raise EncoderError("reward-map: an image reward needs `expert` for its goal frames")
    return run_episode(expert, env, options={"level": level}).frames[-1]


def placement_map(env, model_for, levels: list[int]) -> tuple[dict[str, Any], list]:
    """Rewards of every placement on each level; metrics and (frame, grid, placements)."""
    spearman, auc, place, shown = [], [], [], []
    for level in levels:
        frame, _ = env.reset(options={"level": level})
        placements = env.unwrapped.agent_placements()
        rewards = model_for(level).rewards(placements.frames).numpy()
        spearman.append(distance_spearman(rewards, goal_distances(placements)))
        auc.append(goal_vs_distractor_auc(rewards, placements))
        to_place = training_place_distances(placements)
        if to_place is not None:
            place.append(distance_spearman(rewards, to_place))
        shown.append((frame, heat_grid(placements, rewards), placements))
    return {"kind": "placements", "spearman": nan_mean(spearman),
            "spearman_per_level": spearman, "goal_vs_distractor_auc": nan_mean(auc),
            "auc_per_level": auc, "training_place_spearman": nan_mean(place)}, shown


def expert_progress(env, model_for, levels: list[int], expert: Any,
                    distractor_expert: Any = None) -> tuple[dict[str, Any], list]:
    """Rewards along the expert's episode on each level (every frame, the goal frame too):
    per-episode progress Spearman (of the frames before the goal, as ``arp label`` rates
    them), and the goal frame's lift: its reward minus the frame's before it (Pick Up Cup:
    lifted against grasped). With ``distractor_expert`` (one that reaches the wrong goal,
    e.g. the other cup) the goal-vs-distractor AUC of last frames: the expert's goal frames
    against the frames where the distractor expert ended at its wrong goal."""
    spearman, lift, goal_last, wrong_last, shown = [], [], [], [], []
    for level in levels:
        rollout = run_episode(expert, env, options={"level": level})
        if not rollout.success:
            continue
        rewards = model_for(level).rewards(rollout.frames).numpy()
        spearman.append(episode_spearman(rewards[:-1]))
        lift.append(float(rewards[-1] - rewards[-2]))
        goal_last.append(rewards[-1])
        wrong = None
        if distractor_expert is not None:
            other = run_episode(distractor_expert, env, options={"level": level})
            if other.terminated and not other.success:
                wrong = model_for(level).rewards(other.frames).numpy()
                wrong_last.append(wrong[-1])
        shown.append((rollout.frames[0], (rewards, wrong), None))
    auc = reward_auc(np.array(goal_last), np.array(wrong_last))
    return {"kind": "expert", "spearman": nan_mean(spearman), "spearman_per_level": spearman,
            "goal_frame_lift": nan_mean(lift),
            "goal_frame_lift_share": float(np.mean(np.array(lift) > 0)) if lift else None,
            "goal_vs_distractor_auc": None if np.isnan(auc) else auc,
            "distractor_episodes": len(wrong_last), "auc_per_level": []}, shown


def reward_map_figure(env_id: str, shown: list):
    """Per level, its first frame beside the reward heat map (or the reward curve)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, max(len(shown), 1), figsize=(2.2 * max(len(shown), 1), 4.6),
                             dpi=100, squeeze=False)
    for k, (frame, values, placements) in enumerate(shown):
        axes[0, k].imshow(frame)
        axes[0, k].set_axis_off()
        if placements is None:
            goal, wrong = values
            axes[1, k].plot(goal, marker=".", label="expert")
            if wrong is not None:
                axes[1, k].plot(wrong, marker=".", linestyle="--", label="distractor")
                axes[1, k].legend(fontsize=6)
            axes[1, k].set_xlabel("step (last: goal frame)", fontsize=7)
            continue
        image = axes[1, k].imshow(values, cmap="viridis")
        axes[1, k].plot(*placements.goal[::-1], marker="*", color="red", markersize=9)
        for d in placements.distractors:
            axes[1, k].plot(*d[::-1], marker="X", color="orange", markersize=8)
        axes[1, k].set_axis_off()
        fig.colorbar(image, ax=axes[1, k], fraction=0.046)
    what = ("reward along expert episodes" if all(p is None for _, _, p in shown)
            else "reward per agent position (* goal, x distractors)")
    fig.suptitle(f"{env_id}: {what}", fontsize=8)
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class RewardMaps:
    """What ``arp reward-map`` made: the figures per env (NaN as None), as written to
    ``path`` (``reward_map.json``), and each env's plot."""

    path: Path
    figures: dict[str, dict[str, Any]]
    images: dict[str, Path]


@stage("reward-map")
def reward_map(
    envs: list[str],
    levels: int = 100,
    start_level: int | None = None,
    encoder: dict[str, Any] | None = None,
    reward: dict[str, Any] | None = None,
    instruction: str | None = None,
    expert: str | dict[str, Any] | None = None,
    distractor_expert: str | dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    out_dir: str = "runs/reward_map",
    plot_levels: int = 6,
) -> RewardMaps:
    """Reward maps and their figures for each env over ``levels`` levels.

    Args:
        envs: env ids; grid envs get placement maps, the others expert progress curves.
        levels: how many levels per env, from ``start_level`` (default: the env's own first
            level, so test envs use test levels).
        encoder: encoder spec (default ``{name: mini_clip}``, the shipped mini-CLIP).
        reward: reward spec (default ``{name: cosine, scale: 100}``).
        instruction: the text target; default each env's own instruction.
        expert: expert spec; needed for envs without placements and for image rewards.
        distractor_expert: an expert of the wrong goal (``{name: pickup_cup_script, cup:
            distractor}``): envs without placements then also get a goal-vs-distractor AUC.
        env_kwargs: keyword arguments of every env (a variant file, a frame size).
        out_dir: where ``reward_map.json``, one PNG per env and TensorBoard events go.
        plot_levels: how many levels each figure shows.
    """
    from torch.utils.tensorboard import SummaryWriter

    if levels < 1:
        raise ValueError(f"reward-map: levels must be at least 1, got {levels}")
    policy = EXPERTS.build(expert) if expert is not None else None
    wrong_policy = EXPERTS.build(distractor_expert) if distractor_expert is not None else None
    rew = build_reward(reward or DEFAULT_REWARD)
    if isinstance(rew, StateReward):
        raise ValueError(f"reward: '{rew.name}' reads the env's state, not the frames; a "
                         "reward map measures how a frame reward tracks that state")
    check_envs(envs, rew, policy, wrong_policy)
    encoder_spec = encoder or DEFAULT_ENCODER
    check_checkpoint_field(encoder_spec, "encoder")
    enc = build_encoder(encoder_spec)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, dict[str, Any]] = {}
    images: dict[str, Path] = {}
    with SummaryWriter(str(out / "tensorboard")) as writer:
        for env_id in envs:
            env = gymnasium.make(env_id, **dict(env_kwargs or {}))
            text = instruction or env.unwrapped.instruction
            first = env.unwrapped.variant.start_level if start_level is None else start_level
            seeds = [first + i for i in range(levels)]
            result, shown = env_map(env, enc, rew, text, seeds, policy, wrong_policy)
            env.close()
            figures[env_id] = result
            images[env_id] = log_env_map(writer, out, env_id, result, shown[:plot_levels])
            print(f"arp reward-map: {env_id} over {levels} levels: Spearman "
                  f"{_fmt(result['spearman'])}, goal-vs-distractor AUC "
                  f"{_fmt(result['goal_vs_distractor_auc'])} ({images[env_id]})")
    figures = json_ready(figures)
    path = write_json_atomic(out / "reward_map.json", figures)
    return RewardMaps(path, figures, images)


def check_envs(envs: list[str], rew: Any, policy: Any, wrong_policy: Any) -> None:
    """Every env checked before anything is computed or written: an expert where one is
    needed, and each expert able to play the env it is given."""
    for env_id in envs:
        placements = hasattr(env_class(env_id, "envs"), "agent_placements")
        if not placements and policy is None:
            raise ValueError(f"envs: {env_id} has no agent placements; give `expert` to "
                             "measure rewards along expert episodes")
        users = {"expert": policy if not placements or rew.target == "image" else None,
                 "distractor_expert": wrong_policy if not placements else None}
        for field, user in users.items():  # the experts that will play this env
            if user is not None:
                check_drives(user, env_id, field)


def env_map(env: gymnasium.Env, enc: Any, rew: Any, text: str, seeds: list[int], policy: Any,
            wrong_policy: Any) -> tuple[dict[str, Any], list]:
    """One env's figures over the levels ``seeds`` (placement maps where the env has them,
    expert progress otherwise) and what its figure shows."""
    # a text target is the same on every level: one model, one text embedding
    text_model = RewardModel(enc, rew, text) if rew.target == "text" else None

    def model_for(level: int) -> RewardModel:
        return text_model or RewardModel(enc, rew, goal_frame(env, level, policy))

    if hasattr(env.unwrapped, "agent_placements"):
        result, shown = placement_map(env, model_for, seeds)
    else:
        result, shown = expert_progress(env, model_for, seeds, policy, wrong_policy)
    result |= {"instruction": text, "levels": seeds[:1] + seeds[-1:],
               "encoder_fingerprint": enc.fingerprint, "reward_fingerprint": rew.fingerprint}
    return result, shown


def log_env_map(writer: Any, out: Path, env_id: str, result: dict[str, Any],
                shown: list) -> Path:
    """The env's figure as ``reward_map_<env>.png`` (returned) and in TensorBoard, with its
    headline figures as scalars."""
    image = out / f"reward_map_{env_id.replace('/', '_')}.png"
    fig = reward_map_figure(env_id, shown)
    writer.add_figure(f"reward_map/{env_id}", fig, close=False)
    save_figure_atomic(fig, image)
    for key in ("spearman", "goal_vs_distractor_auc", "goal_frame_lift"):
        if result.get(key) is not None:
            writer.add_scalar(f"reward_map/{env_id}/{key}", result[key])
    return image


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"
