"""The policy contract of deployment: what :func:`arp_lightning.evaluation.rollout.rollout`
hands a policy at every step (paper, section 3.2, "Deployment").

A policy with ``rollout_context(batch)`` supplies its own per-batch context (ARP-RSSM's,
which carries its recurrent state across steps); every other policy (ARP-DT) acts from a
:class:`RolloutContext` through ``policy.act`` over the last K steps.
"""

from __future__ import annotations

from typing import Any

import torch


def stack_frames(per_frame: torch.Tensor, valid: torch.Tensor, frame_stack: int) -> torch.Tensor:
    """Stack the last ``frame_stack`` per-frame inputs for each of the last K positions.

    ``per_frame`` is ``[..., K + S - 1, *item]`` and ``valid`` ``[..., K + S - 1]``; the
    result is ``[..., K, S, *item]`` with invalid (pre-episode) entries zeroed.
    """
    masked = per_frame * valid.reshape(*valid.shape, *([1] * (per_frame.dim() - valid.dim())))
    k = per_frame.shape[valid.dim() - 1] - frame_stack + 1
    return torch.stack(
        [masked.narrow(valid.dim() - 1, s, k) for s in range(frame_stack)], dim=valid.dim()
    )


class RolloutContext:
    """The last S per-frame inputs and the last K encoded steps of every env, laid out as
    the policy's training windows (zeros and mask False before the episode start)."""

    def __init__(self, batch: int, context_length: int, frame_stack: int, device) -> None:
        self.per_frame: torch.Tensor | None = None
        self.frame_valid = torch.zeros(batch, frame_stack, dtype=torch.bool, device=device)
        self.embeddings: torch.Tensor | None = None
        self.mask = torch.zeros(batch, context_length, dtype=torch.bool, device=device)
        self.returns = torch.zeros(batch, context_length, device=device)
        self.actions = torch.zeros(batch, context_length, dtype=torch.long, device=device)
        self.timesteps = torch.zeros(batch, context_length, dtype=torch.long, device=device)

    def push_frame(self, inputs: torch.Tensor) -> torch.Tensor:
        """Append o_t's per-frame inputs [B, ...]; returns the stacked last S [B, S, ...]."""
        if self.per_frame is None:
            self.per_frame = inputs.new_zeros((len(inputs), *self.frame_valid.shape[1:],
                                               *inputs.shape[1:]))
        self.per_frame, self.frame_valid = self.per_frame.roll(-1, 1), self.frame_valid.roll(-1, 1)
        self.per_frame[:, -1], self.frame_valid[:, -1] = inputs, True
        return stack_frames(self.per_frame, self.frame_valid, self.per_frame.shape[1])[:, 0]

    def push_step(self, embedding: torch.Tensor, current_return: torch.Tensor, t: int) -> None:
        """Append step t: its encoded observation [B, E] and R_t; its action comes later."""
        if self.embeddings is None:
            self.embeddings = embedding.new_zeros((len(embedding), self.mask.shape[1],
                                                   embedding.shape[1]))
        for name in ("embeddings", "mask", "returns", "actions", "timesteps"):
            setattr(self, name, getattr(self, name).roll(-1, dims=1))
        self.embeddings[:, -1], self.mask[:, -1] = embedding, True
        self.returns[:, -1], self.actions[:, -1], self.timesteps[:, -1] = current_return, 0, t

    def act(self, policy: Any, generator: torch.Generator | None):
        """Actions [B] (on the CPU) and hidden states [B, W] at the last step."""
        return policy.act(self.embeddings, self.returns, self.actions, self.timesteps,
                          self.mask, generator)
