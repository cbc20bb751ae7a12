"""Scoring a trained policy on train and test envs, and its cycle-consistency (section 4).

Both the :class:`~arp_lightning.callbacks.rollout.RolloutEvaluation` callback and the
``arp evaluate`` / ``arp cycle`` stages go through these functions.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import gymnasium
import numpy as np
import torch

from arp_lightning.encoder import build_encoder
from arp_lightning.evaluation.cycle_consistency import Trajectory, cycle_consistency_table
from arp_lightning.evaluation.rollout import (
    EpisodeRecord,
    OnlineReturn,
    decoded_attrs,
    evaluation_levels,
    reward_model_from_label,
    rollout,
)
from arp_lightning.evaluation.scores import aggregate, expert_normalized_score, expert_reference
from arp_lightning.returns import mean_reward, target_return
from arp_lightning.reward import RewardModel
from arp_lightning.store import TrajectoryStore

OnlineRewards = Literal["measured", "mean"]
ONLINE_REWARDS: tuple[str, ...] = get_args(OnlineRewards)


@dataclass(frozen=True)
class RolloutSettings:
    """How a policy is played for its scores (``arp evaluate``, ``arp cycle`` and the
    training callbacks).

    Args:
        expert: the expert whose success on the same levels normalizes the score; its last
            frames are the goals of goal-conditioned policies and image rewards.
        batch_size: envs stepped together (one policy and one reward call per step).
        seed: seeds the levels (``reset(seed=seed + i)``) and the sampled actions.
        cache_dir: where the expert's results per level set are cached.
        env_kwargs: keyword arguments of the envs (e.g. ``max_episode_steps`` for smoke
            runs), over those the training store was collected with (its ``provenance``),
            which apply otherwise.
        env_instruction: online rewards and text conditioning use each env's own
            instruction (a test env with a new one: CoinRun-bluegem, Maze III, section 4.3);
            false: the training label's.
    """

    expert: str | dict[str, Any] = "maze_bfs"
    batch_size: int = 64
    seed: int = 0
    cache_dir: str | None = "runs/cache/expert"
    env_kwargs: dict[str, Any] | None = None
    env_instruction: bool = False


DEFAULT_ROLLOUT = RolloutSettings()


@dataclass(frozen=True)
class Deployment(OnlineReturn):
    """The online return a rollout conditions on, and the ``env_kwargs`` and instruction of
    the training store (the task's)."""

    env_kwargs: dict[str, Any] = field(default_factory=dict)
    instruction: str | None = None

    @classmethod
    def from_store(cls, policy: Any, train_store: str, label: str | None, quantile: float,
                   online_rewards: OnlineRewards = "measured") -> Deployment:
        """The label's encoder, reward and normalization; R_0 = the returns' ``quantile``.
        ``online_rewards``: "measured" (ARP) or "mean", the control that subtracts the
        label's mean reward at every step whatever the agent sees."""
        if online_rewards not in ONLINE_REWARDS:
            raise ValueError(f"online_rewards: '{online_rewards}' is not one of "
                             f"{', '.join(ONLINE_REWARDS)}")
        store = TrajectoryStore(train_store)
        env_kwargs, instruction = store.env_kwargs, store.instruction
        if label is None:
            store.close()
            return cls(None, None, 0.0, env_kwargs, instruction)
        attrs = decoded_attrs(store.label_attrs(label))
        initial = target_return(store, label, quantile)
        constant = mean_reward(store, label) if online_rewards == "mean" else None
        store.close()
        return cls(reward_model_from_label(attrs, policy.device), attrs, initial, env_kwargs,
                   instruction, constant_reward=constant)

    def env_kwargs_with(self, overrides: Mapping[str, Any] | None) -> dict[str, Any]:
        """The collection's env kwargs, with ``overrides`` (the caller's) winning per key."""
        return {**self.env_kwargs, **dict(overrides or {})}

    def new_instruction(self, env_id: str, env_kwargs: Mapping[str, Any] | None) -> str | None:
        """The env's own instruction where it is not the training task's (CoinRun-bluegem,
        Maze III: section 4.3); None otherwise."""
        text = env_instruction(env_id, env_kwargs)
        return text if text and text != self.instruction else None

    def with_instruction(self, text: str | None) -> Deployment:
        """This deployment with its online reward measured against ``text`` instead of the
        task's instruction; itself for image rewards and for labels against another text
        (the random-text ablation keeps its text)."""
        model = self.reward_model
        if (text is None or model is None or model.reward.target != "text"
                or model.target != self.instruction):
            return self
        return replace(self, reward_model=RewardModel(model.encoder, model.reward, text),
                       label_attrs={**(self.label_attrs or {}), "instruction": text})

    @contextmanager
    def instructed(self, policy: Any, text: str | None) -> Iterator[None]:
        """Within the block a text-conditioned policy (InstructRL, GC-InstructRL) trained on
        the task's instruction is conditioned on ``text`` instead; others are left alone."""
        hp = policy.hparams
        if text is None or hp.get("conditioning") != "text" or hp.get("instruction") != \
                self.instruction:
            yield
            return
        saved = policy.instruction_embedding
        with torch.no_grad():
            embedding = build_encoder(hp.text_encoder).encode_text([text])[0].float()
        policy.instruction_embedding = embedding.to(saved.device)
        try:
            yield
        finally:
            policy.instruction_embedding = saved

    def needs_goals(self, policy: Any) -> bool:
        image_reward = self.reward_model is not None and self.reward_model.reward.target == "image"
        return bool(policy.hparams.get("goal_conditioned")) or image_reward

    def play(self, policy: Any, env_id: str, levels, goal_frames, env_instruction: bool = False,
             **kwargs) -> list[EpisodeRecord]:
        """:func:`rollout` of ``levels``; with ``env_instruction``, against the env's own
        instruction where it has a new one (:meth:`new_instruction`)."""
        text = (self.new_instruction(env_id, kwargs.get("env_kwargs")) if env_instruction
                else None)
        deployed = self.with_instruction(text)
        with self.instructed(policy, text):
            return rollout(policy, env_id, levels, deployed,
                           goal_frames if deployed.needs_goals(policy) else None, **kwargs)


def env_attribute(env_id: str, name: str, env_kwargs: Mapping[str, Any] | None = None,
                  default: Any = None) -> Any:
    """What the unwrapped env declares as ``name`` (its variant's ``instruction``, its
    ``outcomes``), or ``default``."""
    env = gymnasium.make(env_id, **dict(env_kwargs or {}))
    try:
        return getattr(env.unwrapped, name, default)
    finally:
        env.close()


def env_instruction(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> str | None:
    """The instruction an env's variant declares (the unwrapped env's ``instruction``)."""
    return env_attribute(env_id, "instruction", env_kwargs)


def evaluate_policy(
    policy: Any,
    deployment: Deployment,
    envs: Mapping[str, str],
    episodes: int = 100,
    settings: RolloutSettings = DEFAULT_ROLLOUT,
    record: int = 2,
    rank: int = 0,
    world_size: int = 1,
) -> tuple[dict[str, float], dict[str, list[EpisodeRecord]]]:
    """``episodes`` levels per env (this rank plays every ``world_size``-th one), the first
    ``record`` of them recorded; returns ``{"<env>/success_rate",
    "<env>/expert_normalized_score", "<env>/goal_misgeneralization", "<env>/outcome/<name>"
    (where the env declares ``outcomes``), ...}`` and the episodes."""
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    env_kwargs = deployment.env_kwargs_with(settings.env_kwargs)
    metrics, played = {}, {}
    for name, env_id in envs.items():
        levels = evaluation_levels(env_id, episodes, settings.seed, env_kwargs)
        ref = expert_reference(env_id, levels, settings.expert, settings.cache_dir, env_kwargs)
        mine = np.arange(rank, len(levels), world_size)
        records = deployment.play(
            policy, env_id, [levels[i] for i in mine], ref.goal_frames[mine],
            settings.env_instruction, batch_size=settings.batch_size,
            record=record if rank == 0 else 0, seed=settings.seed + rank, env_kwargs=env_kwargs,
        )
        scores = aggregate(records, policy.device,
                           env_attribute(env_id, "outcomes", env_kwargs, ()))
        metrics.update({f"{name}/{k}": v for k, v in scores.items()})
        metrics[f"{name}/expert_success_rate"] = ref.success_rate
        metrics[f"{name}/expert_normalized_score"] = expert_normalized_score(
            scores["success_rate"], ref.success_rate
        )
        played[name] = records
    return metrics, played


def policy_cycle_consistency(
    policy: Any,
    deployment: Deployment,
    env_id: str,
    levels: int = 10,
    attempts: int = 8,
    last_steps: int = 10,
    settings: RolloutSettings = DEFAULT_ROLLOUT,
) -> tuple[dict[str, float], list[Trajectory]]:
    """Cycle-consistency of the policy's hidden states on ``levels`` test levels (appendix D),
    and the trajectories it compares.

    Each level is played ``attempts`` times with sampled actions; its first success and
    first failure (where they exist) enter the three pair types of the paper's Table 3.
    """
    env_kwargs = deployment.env_kwargs_with(settings.env_kwargs)
    level_ids = evaluation_levels(env_id, levels, settings.seed, env_kwargs)
    ref = expert_reference(env_id, level_ids, settings.expert, settings.cache_dir, env_kwargs)
    repeated = [lv for lv in level_ids for _ in range(attempts)]
    goals = np.repeat(ref.goal_frames, attempts, axis=0)
    records = deployment.play(
        policy, env_id, repeated, goals, settings.env_instruction,
        batch_size=settings.batch_size, keep_hidden=True, seed=settings.seed,
        env_kwargs=env_kwargs)
    chosen: dict[tuple[int, bool], Trajectory] = {}
    for r in records:
        chosen.setdefault((r.level, r.success), Trajectory(torch.stack(r.hidden), r.level,
                                                           r.success))
    table = cycle_consistency_table(list(chosen.values()), last_steps)
    table["levels_with_both"] = float(sum((lv, True) in chosen and (lv, False) in chosen
                                          for lv in set(level_ids)))
    table["success_rate"] = float(np.mean([r.success for r in records]))
    return table, list(chosen.values())
