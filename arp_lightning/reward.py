"""Rewards and the reward model: r_t = s(f_vis(o_t), f_txt(x)) (paper, section 3.1).

A :class:`Reward` scores image embeddings against one target embedding (the instruction's
text embedding, or a goal frame's image embedding). :class:`RewardModel` ties an
:class:`~arp_lightning.encoder.Encoder`, a reward and a target together; its
:meth:`RewardModel.rewards` is the single path from frames to rewards used by labelling and
by online evaluation.

A :class:`StateReward` reads the env's privileged state instead of the frame (an ``info``
entry of each frame, such as ``goal_distance``): a diagnostic, never a default, that tells
how much a return-conditioned policy could do with a perfect reward. Its
:class:`StateRewardModel` takes the place of the reward model in both paths; ``arp label``
gets the entry by replaying each stored episode (:mod:`arp_lightning.replay`).

Building rewards from configs (plugins in ``plugins/rewards``)::

    build_reward({"name": "cosine", "scale": 100.0})
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import torch

from arp_lightning.encoder import Encoder, EncoderError, Frames, joined_fingerprint
from arp_lightning.fingerprint import fingerprint


class Reward:
    """s(image embedding, target embedding) -> one float32 reward per frame.

    ``target`` says what the target embedding is made from: ``"text"`` (the instruction)
    or ``"image"`` (a goal frame). Subclasses implement :meth:`score` and :meth:`config`.
    """

    name: ClassVar[str]
    target: ClassVar[str] = "text"

    def score(self, image_emb: torch.Tensor, target_emb: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def config(self) -> dict[str, Any]:
        """The settings that change the reward's values (recorded with labels)."""
        raise NotImplementedError

    def __call__(self, image_emb: torch.Tensor, target_emb: torch.Tensor) -> torch.Tensor:
        """Rewards [B] for image embeddings [B, D] and a target [D] (or one per frame [B, D])."""
        if image_emb.ndim != 2 or target_emb.shape[-1] != image_emb.shape[1]:
            raise EncoderError(
                f"reward '{self.name}': image embeddings [B, D] and a target [D] or [B, D] with "
                f"the same D, got {list(image_emb.shape)} and {list(target_emb.shape)}"
            )
        target_emb = target_emb.expand_as(image_emb) if target_emb.ndim == 1 else target_emb
        return self.score(image_emb.float(), target_emb.float().to(image_emb.device))

    @property
    def fingerprint(self) -> str:
        return fingerprint({"name": self.name, **self.config()})


Target = str | np.ndarray | torch.Tensor


class RewardModel(torch.nn.Module):
    """Frames -> rewards for one target: the path shared by ``arp label`` and online evaluation.

    ``target`` is the instruction (a string) for text rewards, or a uint8 goal frame
    [H, W, 3] for image rewards; its embedding is computed once. ``None`` is allowed for
    image rewards whose goal differs per frame: pass ``target_emb`` to
    :meth:`rewards_from_embeddings` then (``arp label`` does, with each episode's final frame).
    """

    def __init__(self, encoder: Encoder, reward: Reward, target: Target | None) -> None:
        super().__init__()
        self.encoder = encoder
        self.reward = reward
        if reward.target == "text" and not isinstance(target, str):
            raise EncoderError(f"reward '{reward.name}' needs a text target (an instruction)")
        if reward.target == "image" and isinstance(target, str):
            raise EncoderError(f"reward '{reward.name}' needs a goal frame [H, W, 3], got text")
        self.target = target
        self._target_emb: torch.Tensor | None = None

    @torch.no_grad()
    def embed_target(self, target: Target) -> torch.Tensor:
        """The target embedding [D]: text via the text tower, a goal frame via the vision tower."""
        if isinstance(target, str):
            return self.encoder.encode_text([target])[0]
        frame = target if isinstance(target, torch.Tensor) else torch.from_numpy(np.asarray(target))
        return self.encoder.encode_images(frame[None])[0]

    @property
    def target_embedding(self) -> torch.Tensor:
        if self.target is None:
            raise EncoderError(f"reward '{self.reward.name}': no goal frame was given")
        if self._target_emb is None:
            self._target_emb = self.embed_target(self.target)
        return self._target_emb

    @torch.no_grad()
    def embed(self, frames: Frames) -> torch.Tensor:
        """Image embeddings float32 [B, D] (what ``arp label`` can cache as features)."""
        return self.encoder.encode_images(frames)

    @torch.no_grad()
    def embed_with_bases(self, frames: Frames, patches: bool = False) -> dict[str, torch.Tensor]:
        """:meth:`embed` keyed by the encoder's fingerprint, together with the embeddings of
        the encoders it is built on (and with ``patches`` the patch tokens), from the same
        vision-tower pass."""
        return self.encoder.encode_images_with_bases(frames, patches)

    @torch.no_grad()
    def rewards_from_embeddings(
        self, image_emb: torch.Tensor, target_emb: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Rewards [B] from image embeddings; ``target_emb`` [B, D] overrides the target per row."""
        return self.reward(image_emb, self.target_embedding if target_emb is None else target_emb)

    def rewards(self, frames: Frames) -> torch.Tensor:
        """r_t = s(f_vis(o_t), f_txt(x)) for uint8 frames [B, H, W, 3] -> float32 [B]."""
        return self.rewards_from_embeddings(self.embed(frames))

    @property
    def fingerprint(self) -> str:
        target = target_description(self.target)
        return joined_fingerprint(self.encoder.fingerprint, self.reward.fingerprint, target)


class StateReward:
    """r_t from the env's own ``info[info_key]`` of o_t (privileged state, not the frame).

    ``diagnostic`` marks it in reports: a ceiling, not a method a deployed agent can use.
    Subclasses implement :meth:`score` and :meth:`config`.
    """

    name: ClassVar[str]
    target: ClassVar[str] = "state"
    info_key: ClassVar[str]
    diagnostic: ClassVar[bool] = True

    def score(self, values: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def config(self) -> dict[str, Any]:
        raise NotImplementedError

    def __call__(self, values: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Rewards float32 [B] for the ``info_key`` values [B] of B frames."""
        return self.score(torch.as_tensor(np.asarray(values, np.float32)))

    @property
    def fingerprint(self) -> str:
        return fingerprint({"name": self.name, "info_key": self.info_key, **self.config()})


class StateRewardModel(torch.nn.Module):
    """The reward model of a :class:`StateReward`: rewards from the ``info`` of the frames,
    for ``arp label`` (replayed episodes) and online evaluation (the rollout's env)."""

    target = None

    def __init__(self, reward: StateReward) -> None:
        super().__init__()
        self.reward = reward

    @torch.no_grad()
    def rewards_from_info(self, info: Mapping[str, Any], env_id: str) -> torch.Tensor:
        """Rewards [B] from a (vector) env's ``info`` of the current frames."""
        key = self.reward.info_key
        if key not in info:
            raise EncoderError(f"reward '{self.reward.name}' reads info[{key!r}], which "
                               f"{env_id} does not report (it has {sorted(info)})")
        return self.reward(info[key])

    @property
    def fingerprint(self) -> str:
        return joined_fingerprint(self.reward.fingerprint, "env state")


AnyReward = Reward | StateReward
AnyRewardModel = RewardModel | StateRewardModel


def reward_model(encoder: Encoder, reward: AnyReward, target: Target | None) -> AnyRewardModel:
    """The reward model of ``reward``: frames through ``encoder`` against ``target``, or the
    env's state for a :class:`StateReward` (which needs neither)."""
    if isinstance(reward, StateReward):
        return StateRewardModel(reward)
    return RewardModel(encoder, reward, target)


def target_description(target: Target | None) -> str:
    """A JSON-able identity of a target: the text itself, or a digest of a goal frame."""
    if target is None:
        return "per-frame goals"
    if isinstance(target, str):
        return target
    array = target.cpu().numpy() if isinstance(target, torch.Tensor) else np.asarray(target)
    return f"image:{list(array.shape)}:{fingerprint(np.ascontiguousarray(array).tobytes())}"


def build_reward(spec: str | Mapping[str, Any], **overrides: Any) -> AnyReward:
    """A reward from its registry spec (``{"name": "cosine", "scale": 100.0}``)."""
    from arp_lightning.registry import REWARDS

    reward = REWARDS.build(spec, **overrides)
    if not isinstance(reward, (Reward, StateReward)):
        raise EncoderError(f"reward spec {spec!r} built a {type(reward).__name__}, not a Reward")
    return reward
