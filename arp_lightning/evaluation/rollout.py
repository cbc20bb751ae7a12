"""Deployment of a trained policy in batched vector envs (paper, section 3.2, "Deployment").

The policy starts from a target return, a quantile of the dataset's returns (0.9 in the
paper for Procgen), and after acting on o_t subtracts the reward measured online on that
frame: R_{t+1} = R_t - r_t, with r_t normalized exactly as the labels were (the label's
``reward_offset`` and ``return_scale``). Rewards come from the same
:class:`~arp_lightning.encoder.RewardModel` path as ``arp label``, one batched call per
step for all running envs (and once per distinct frame: :mod:`.frame_memo`); the policy is
called once per step for all of them too.
When the policy's frozen encoder is the reward encoder or the base it is built on (ARP-DT+'s
adapters over the policy's CLIP), that one reward pass also gives the policy's inputs (the
image embeddings, or the patch tokens of the same pass).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
import torch

from arp_lightning.encoder import RewardModel, build_encoder, build_reward, patch_key
from arp_lightning.evaluation.frame_memo import FrameMemo
from arp_lightning.models.policy import RolloutContext
from arp_lightning.returns import next_return


@dataclass
class EpisodeRecord:
    """One evaluation episode; frames, rewards and hidden states only where recorded.

    ``misgeneralized``: the episode reached the training goal's place without success
    (the env's ``info["misgeneralized"]``); None where the env declares no such place.
    ``outcome``: how it ended, where the env says (``info["outcome"]``; "timed_out" for an
    episode still "running" at the step limit). ``info``: the ``keep_info`` entries of the
    env's ``info``, from the reset and every step (``length + 1`` values each).
    """

    level: int
    success: bool = False
    length: int = 0
    misgeneralized: bool | None = None
    outcome: str | None = None
    frames: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    hidden: list[torch.Tensor] = field(default_factory=list)
    info: dict[str, list[np.ndarray]] = field(default_factory=dict)


def decoded_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """Label attributes with their JSON-encoded specs (encoder, reward) decoded."""
    out = dict(attrs)
    for key in ("encoder", "reward"):
        if isinstance(out.get(key), str):
            out[key] = json.loads(out[key])
    return out


def reward_model_from_label(
    attrs: Mapping[str, Any], device: str | torch.device = "cpu"
) -> RewardModel:
    """The encoder + reward + instruction that produced a label, rebuilt for online use.

    An image reward (GC-DT) gets its goal per environment at rollout time instead.
    """
    attrs = decoded_attrs(attrs)
    encoder = build_encoder({**attrs["encoder"], "device": str(device)})
    reward = build_reward(attrs["reward"])
    target = attrs["instruction"] if reward.target == "text" else None
    return RewardModel(encoder, reward, target).to(device)


def evaluation_levels(
    env_id: str, episodes: int, seed: int, env_kwargs: Mapping[str, Any] | None = None
) -> list[int]:
    """The level seeds that ``reset(seed=seed + i)`` draws, i < episodes (Procgen style)."""
    env = gymnasium.make(env_id, **dict(env_kwargs or {}))
    try:
        return [int(env.reset(seed=seed + i)[1]["level_seed"]) for i in range(episodes)]
    finally:
        env.close()


@torch.no_grad()
def rollout(
    policy: Any,
    env_id: str,
    levels: Sequence[int],
    reward_model: RewardModel | None = None,
    label_attrs: Mapping[str, Any] | None = None,
    initial_return: float = 0.0,
    goal_frames: np.ndarray | None = None,
    batch_size: int = 64,
    record: int = 0,
    keep_hidden: bool = False,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    keep_info: Sequence[str] = (),
) -> list[EpisodeRecord]:
    """Play one episode per level with batched policy and reward calls.

    ``policy`` is an :class:`~arp_lightning.models.arp_dt.ARPDecisionTransformer` (its
    ``act``, ``obs_encoder`` and hyperparameters) or a policy with its own
    ``rollout_context`` (:meth:`RolloutContext.act`). ``reward_model`` and ``label_attrs``
    give the online rewards and the return update; ``goal_frames`` [len(levels), H, W, 3]
    are the goals of goal-conditioned policies and image rewards. The first ``record``
    episodes keep their frames and reward curves; ``keep_hidden`` keeps hidden states;
    ``keep_info`` names the env's ``info`` entries every episode keeps (e.g. the gripper's
    position, for what an agent did: ``bench/bench_after_miss.py``).
    """
    h = policy.hparams
    device = policy.device
    generator = torch.Generator().manual_seed(seed)
    records = [EpisodeRecord(level=int(lv)) for lv in levels]
    for start in range(0, len(levels), batch_size):
        chunk = records[start : start + batch_size]
        goals = None if goal_frames is None else torch.as_tensor(
            goal_frames[start : start + len(chunk)], device=device)
        _rollout_batch(policy, env_id, chunk, start, reward_model, label_attrs,
                       initial_return, goals, record, keep_hidden, generator, device,
                       h.context_length, h.frame_stack, dict(env_kwargs or {}), keep_info)
    return records


def _rollout_batch(policy, env_id, chunk, first_index, reward_model, label_attrs,
                   initial_return, goals, record, keep_hidden, generator, device,
                   context_length, frame_stack, env_kwargs, keep_info) -> None:
    b = len(chunk)
    envs = gymnasium.make_vec(env_id, num_envs=b, vectorization_mode="vector_entry_point",
                              **env_kwargs)
    try:
        obs, info = envs.reset(seed=first_index, options={"level": [r.level for r in chunk]})
        _keep_info(chunk, info, keep_info, np.arange(b))
        context = (policy.rollout_context(b) if hasattr(policy, "rollout_context")
                   else RolloutContext(b, context_length, frame_stack, device))
        goal_embedding = (
            policy.embed_goal(policy.goal_inputs(goals)) if policy.hparams.get("goal_conditioned")
            else None
        )
        reward_targets = None
        if reward_model is not None and reward_model.reward.target == "image":
            if goals is None:
                raise ValueError(f"{env_id}: an image reward needs goal frames for its levels")
            reward_targets = reward_model.embed(goals)
        shared_key = _shared_input_key(policy)
        wants_patches = reward_model is not None and shared_key == patch_key(
            reward_model.encoder.patch_encoder.fingerprint)
        embed = (FrameMemo(lambda f: reward_model.embed_with_bases(f, wants_patches))
                 if reward_model is not None else lambda f: {})
        frame_inputs = (FrameMemo(policy.obs_encoder.frame_inputs)
                        if getattr(policy.obs_encoder, "encoder", None) is not None
                        else policy.obs_encoder.frame_inputs)  # a frozen encoder's pass
        current = torch.full((b,), float(initial_return), device=device)
        done = np.zeros(b, bool)
        t = 0
        while not done.all():
            active = torch.from_numpy(~done).to(device)
            frames = torch.from_numpy(np.asarray(obs)).to(device)[active]
            embeddings = embed(frames)
            inputs = embeddings.get(shared_key)
            if inputs is None:
                inputs = frame_inputs(frames)
            stacked = context.push_frame(_scatter(inputs, active))[active]
            goal = goal_embedding[active] if goal_embedding is not None else None
            embedding = policy.embed_observations(stacked[:, None], goal)[:, 0]
            context.push_step(_scatter(embedding, active), current, t)
            actions, hidden = context.act(policy, generator)
            context.actions[:, -1] = actions.to(device)
            rewards = None
            if reward_model is not None:
                targets = None if reward_targets is None else reward_targets[active]
                image_emb = embeddings[reward_model.encoder.fingerprint]
                rewards = _scatter(reward_model.rewards_from_embeddings(image_emb, targets), active)
                current = next_return(current, rewards, label_attrs)
            for i in np.flatnonzero(~done):
                r = chunk[i]
                if first_index + i < record:
                    r.frames.append(np.asarray(obs[i]).copy())
                    if rewards is not None:
                        r.rewards.append(float(rewards[i]))
                    r.returns.append(float(context.returns[i, -1]))
                if keep_hidden:
                    r.hidden.append(hidden[i].cpu())
            obs, _, terminated, truncated, info = envs.step(actions.numpy())
            _keep_info(chunk, info, keep_info, np.flatnonzero(~done))
            t += 1
            finished = (terminated | truncated) & ~done
            for i in np.flatnonzero(finished):
                finish_episode(chunk[i], info, i, t)
                if first_index + i < record:
                    chunk[i].frames.append(np.asarray(obs[i]).copy())
            done |= finished
    finally:
        envs.close()


def _keep_info(chunk: list[EpisodeRecord], info: Mapping[str, np.ndarray],
               keys: Sequence[str], playing: np.ndarray) -> None:
    for key in keys:
        if key not in info:
            raise ValueError(f"keep_info: the env's info has no {key!r} (it has {sorted(info)})")
        for i in playing:
            chunk[i].info.setdefault(key, []).append(np.asarray(info[key][i]).copy())


def finish_episode(record: EpisodeRecord, info: Mapping[str, np.ndarray], i: int,
                   length: int) -> None:
    """Record how sub-env ``i`` of a vector env ended, from its last step's ``info``."""
    record.success, record.length = bool(info["success"][i]), length
    if "misgeneralized" in info:
        record.misgeneralized = bool(info["misgeneralized"][i])
    if "outcome" in info:
        outcome = str(info["outcome"][i])
        record.outcome = "timed_out" if outcome == "running" else outcome


def _shared_input_key(policy: Any) -> str | None:
    """Where the policy's per-frame inputs are among the reward pass's outputs: its frozen
    encoder's embedding (the fingerprint) or patch tokens (:func:`patch_key`); None when
    they are something else (e.g. raw frames for a CNN)."""
    encoder = getattr(policy.obs_encoder, "encoder", None)
    output = getattr(policy.obs_encoder, "encoder_output", None)
    if encoder is None or output is None:
        return None
    return patch_key(encoder.fingerprint) if output == "patches" else encoder.fingerprint


def _scatter(values: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
    """Rows of running envs back into a full batch; finished envs get zeros."""
    full = values.new_zeros((len(active), *values.shape[1:]))
    full[active] = values
    return full
