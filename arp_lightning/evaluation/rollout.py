"""Deployment of a trained policy in batched vector envs (paper, section 3.2, "Deployment").

The policy starts from a target return, a quantile of the dataset's returns (0.9 in the
paper for Procgen), and after acting on o_t subtracts the reward measured online on that
frame: R_{t+1} = R_t - r_t, with r_t normalized exactly as the labels were (the label's
``reward_offset`` and ``return_scale``). Rewards come from the same
:class:`~arp_lightning.reward.RewardModel` path as ``arp label``, one batched call per
step for all running envs (and once per distinct frame: :mod:`.frame_memo`); the policy is
called once per step for all of them too.
When the policy's frozen encoder is the reward encoder or the base it is built on (ARP-DT+'s
adapters over the policy's CLIP), that one reward pass also gives the policy's inputs (the
image embeddings, or the patch tokens of the same pass).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np
import torch

from arp_lightning.encoder import build_encoder, patch_key
from arp_lightning.evaluation.frame_memo import FrameMemo
from arp_lightning.models.policy import RolloutContext
from arp_lightning.returns import next_return
from arp_lightning.reward import (
    AnyRewardModel,
    RewardModel,
    StateReward,
    StateRewardModel,
    build_reward,
)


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
) -> AnyRewardModel:
    """The encoder + reward + instruction that produced a label, rebuilt for online use.

    An image reward (GC-DT) gets its goal per environment at rollout time instead; a state
    reward (the diagnostic oracle) needs no encoder, only the rollout env's ``info``.
    """
    attrs = decoded_attrs(attrs)
    reward = build_reward(attrs["reward"])
    if isinstance(reward, StateReward):
        return StateRewardModel(reward)
    encoder = build_encoder({**attrs["encoder"], "device": str(device)})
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


@dataclass(frozen=True)
class OnlineReturn:
    """The return a policy is conditioned on at deployment (section 3.2): R_0 =
    ``initial_return``, then R_{t+1} = R_t - (r_t - m) / scale after acting on o_t, with r_t
    measured on o_t by ``reward_model`` and m, scale the label's (``label_attrs``:
    ``reward_offset``, ``return_scale``). Without a reward model the return stays R_0.
    With a ``constant_reward`` c, every step subtracts (c - m) / scale instead of the measured
    reward's share: the control in which R_t counts steps and says nothing of what is seen."""

    reward_model: AnyRewardModel | None
    label_attrs: Mapping[str, Any] | None
    initial_return: float
    constant_reward: float | None = field(default=None, kw_only=True)


NO_RETURN = OnlineReturn(None, None, 0.0)


@dataclass(frozen=True)
class Keep:
    """What a rollout keeps of its episodes besides how they ended: the frames, rewards and
    returns of the first ``record`` episodes, every step's hidden state (``hidden``) and the
    env's ``info`` entries named in ``info``."""

    record: int = 0
    hidden: bool = False
    info: tuple[str, ...] = ()


@torch.no_grad()
def rollout(
    policy: Any,
    env_id: str,
    levels: Sequence[int],
    online: OnlineReturn = NO_RETURN,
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
    ``rollout_context`` (:meth:`RolloutContext.act`). ``online`` gives the online rewards
    and the return update; ``goal_frames`` [len(levels), H, W, 3] are the goals of
    goal-conditioned policies and image rewards. The first ``record`` episodes keep their
    frames and reward curves; ``keep_hidden`` keeps hidden states; ``keep_info`` names the
    env's ``info`` entries every episode keeps (e.g. the gripper's position, for what an
    agent did: ``bench/bench_after_miss.py``).
    """
    keep = Keep(record, keep_hidden, tuple(keep_info))
    generator = torch.Generator().manual_seed(seed)
    records = [EpisodeRecord(level=int(lv)) for lv in levels]
    for start in range(0, len(levels), batch_size):
        chunk = records[start : start + batch_size]
        goals = None if goal_frames is None else torch.as_tensor(
            goal_frames[start : start + len(chunk)], device=policy.device)
        _rollout_batch(policy, env_id, dict(env_kwargs or {}), chunk, start, online, goals,
                       keep, generator)
    return records


def _rollout_batch(policy: Any, env_id: str, env_kwargs: dict[str, Any],
                   chunk: list[EpisodeRecord], first_index: int, online: OnlineReturn,
                   goals: torch.Tensor | None, keep: Keep, generator: torch.Generator) -> None:
    """Play the levels of ``chunk`` (episodes ``first_index`` on) together in one vector env
    until every episode has ended."""
    b, device, reward_model = len(chunk), policy.device, online.reward_model
    frame_model = reward_model if isinstance(reward_model, RewardModel) else None
    envs = gymnasium.make_vec(env_id, num_envs=b, vectorization_mode="vector_entry_point",
                              **env_kwargs)
    try:
        obs, info = envs.reset(seed=first_index, options={"level": [r.level for r in chunk]})
        _keep_info(chunk, info, keep.info, np.arange(b))
        context = (policy.rollout_context(b) if hasattr(policy, "rollout_context")
                   else RolloutContext(b, policy.hparams.context_length,
                                       policy.hparams.frame_stack, device))
        goal_embedding = (
            policy.embed_goal(policy.goal_inputs(goals)) if policy.hparams.get("goal_conditioned")
            else None
        )
        reward_targets = _reward_targets(frame_model, goals, env_id)
        encode = _frame_encoders(policy, frame_model)
        current = torch.full((b,), float(online.initial_return), device=device)
        done = np.zeros(b, bool)
        t = 0
        while not done.all():
            active = torch.from_numpy(~done).to(device)
            frames = torch.from_numpy(np.asarray(obs)).to(device)[active]
            inputs, image_embeddings = encode(frames)
            stacked = context.push_frame(_scatter(inputs, active))[active]
            goal = goal_embedding[active] if goal_embedding is not None else None
            embedding = policy.embed_observations(stacked[:, None], goal)[:, 0]
            context.push_step(_scatter(embedding, active), current, t)
            actions, hidden = context.act(policy, generator)
            context.actions[:, -1] = actions.to(device)
            rewards = None
            if frame_model is not None:
                targets = None if reward_targets is None else reward_targets[active]
                rewards = _scatter(frame_model.rewards_from_embeddings(image_embeddings, targets),
                                   active)
            elif reward_model is not None:  # a state reward: the env's info of these frames
                rewards = reward_model.rewards_from_info(info, env_id).to(device)
            if rewards is not None:
                if online.constant_reward is not None:
                    rewards = torch.full_like(rewards, online.constant_reward)
                current = next_return(current, rewards, online.label_attrs)
            _keep_step(chunk, first_index, keep, obs, rewards, context, hidden, done)
            obs, _, terminated, truncated, info = envs.step(actions.numpy())
            _keep_info(chunk, info, keep.info, np.flatnonzero(~done))
            t += 1
            finished = (terminated | truncated) & ~done
            for i in np.flatnonzero(finished):
                finish_episode(chunk[i], info, i, t)
                if first_index + i < keep.record:
                    chunk[i].frames.append(np.asarray(obs[i]).copy())
            done |= finished
    finally:
        envs.close()


def _reward_targets(reward_model: RewardModel | None, goals: torch.Tensor | None,
                    env_id: str) -> torch.Tensor | None:
    """The goal frames' embeddings, the targets of an image reward (None for a text one)."""
    if reward_model is None or reward_model.reward.target != "image":
        return None
    if goals is None:
        raise ValueError(f"{env_id}: an image reward needs goal frames for its levels")
    return reward_model.embed(goals)


def _frame_encoders(policy: Any, reward_model: RewardModel | None) -> Callable[
        [torch.Tensor], tuple[torch.Tensor, torch.Tensor | None]]:
    """``encode(frames)`` -> (the policy's inputs, the reward model's image embeddings).

    One reward pass per distinct frame (:class:`FrameMemo`), whose outputs are the policy's
    inputs too where it reads the same frozen encoder's (:func:`_shared_input_key`); the
    policy's own pass otherwise.
    """
    shared_key = _shared_input_key(policy)
    embed = None
    if reward_model is not None:
        wants_patches = shared_key == patch_key(reward_model.encoder.patch_encoder.fingerprint)
        embed = FrameMemo(lambda f: reward_model.embed_with_bases(f, wants_patches))
    frame_inputs = (FrameMemo(policy.obs_encoder.frame_inputs)
                    if getattr(policy.obs_encoder, "encoder", None) is not None
                    else policy.obs_encoder.frame_inputs)  # a frozen encoder's pass

    def encode(frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        embeddings = embed(frames) if embed is not None else {}
        inputs = embeddings.get(shared_key)
        if inputs is None:
            inputs = frame_inputs(frames)
        return inputs, (None if reward_model is None
                        else embeddings[reward_model.encoder.fingerprint])

    return encode


def _keep_step(chunk: list[EpisodeRecord], first_index: int, keep: Keep, obs: np.ndarray,
               rewards: torch.Tensor | None, context: RolloutContext, hidden: torch.Tensor,
               done: np.ndarray) -> None:
    """Add one step to the running episodes: frame, reward and return where recorded, the
    hidden state where kept."""
    for i in np.flatnonzero(~done):
        r = chunk[i]
        if first_index + i < keep.record:
            r.frames.append(np.asarray(obs[i]).copy())
            if rewards is not None:
                r.rewards.append(float(rewards[i]))
            r.returns.append(float(context.returns[i, -1]))
        if keep.hidden:
            r.hidden.append(hidden[i].cpu())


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
