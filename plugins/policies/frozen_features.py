"""Frozen multimodal-encoder features through a trainable adapter, as the policy's eyes."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from arp_lightning.registry import POLICIES
from arp_lightning_plugins.policies.frozen import FrozenEncoderPolicy


@POLICIES.register("frozen_features")
class FrozenFeatures(FrozenEncoderPolicy):
    """Image embeddings of a frozen encoder (computed here, or read from the store's
    ``features/<name>`` cache by the DataModule) through a trainable two-layer adapter.

    ``frame_inputs`` maps ``uint8`` frames ``[N, H, W, 3]`` to the per-frame features
    ``[N, D]`` that the cache holds; ``forward`` takes ``[N, S, D]`` (S stacked frames).
    """

    encoder_output = "embedding"

    def __init__(
        self,
        encoder: Mapping[str, Any] | str,
        frame_stack: int = 1,
        hidden_dim: int = 256,
        out_dim: int = 256,
    ) -> None:
        super().__init__(encoder)
        dim = self.encoder.embed_dim * frame_stack
        self.adapter = nn.Sequential(
            nn.Linear(dim, hidden_dim), nn.GELU(), nn.Linear(hidden_dim, out_dim), nn.GELU()
        )
        self.frame_stack = frame_stack
        self.out_dim = out_dim

    @torch.no_grad()
    def frame_inputs(self, frames: torch.Tensor) -> torch.Tensor:
        return self.encoder.encode_images(frames)

    def forward(self, stacked: torch.Tensor) -> torch.Tensor:
        n, s, d = stacked.shape
        if s != self.frame_stack or d != self.encoder.embed_dim:
            raise ValueError(
                f"frozen_features expects [N, {self.frame_stack}, {self.encoder.embed_dim}] "
                f"features, got {list(stacked.shape)}"
            )
        return self.adapter(F.normalize(stacked.float(), dim=-1).reshape(n, s * d))
