"""The frozen encoder's patch tokens through a small trainable conv pool, as the policy's eyes.

A pooled image embedding cannot say where the walls or the agent are; the vision tower's
last-block patch tokens (one per image patch, 8 x 8 for the mini-CLIP) still can. The same
tokens come out of the pass that gives the reward (:meth:`Encoder.encode_images_with_bases`),
so online the policy costs no extra encoder pass, and ``arp label --caches.patch_tokens
<name>`` caches them in the store for training.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import nn

from arp_lightning.registry import POLICIES
from arp_lightning_plugins.policies.frozen import FrozenEncoderPolicy


@POLICIES.register("frozen_patch_tokens")
class FrozenPatchTokens(FrozenEncoderPolicy):
    """Patch tokens [N, S, h, w, C] (S stacked frames) -> [N, out_dim].

    The S frames' tokens are concatenated per patch and mixed by a 1x1 conv to ``channels``,
    then two 3x3 convs see neighbouring patches before a linear layer reads the grid. The
    tokens enter as the tower gives them: normalizing each token (a parameter-free layer
    norm) slowed fitting the Maze I demonstrations by about a third in a pilot.
    ``frame_inputs`` maps ``uint8`` frames [N, H, W, 3] to the tokens the cache holds.
    """

    encoder_output = "patches"

    def __init__(
        self,
        encoder: Mapping[str, Any] | str,
        frame_stack: int = 1,
        channels: int = 32,
        out_dim: int = 128,
    ) -> None:
        super().__init__(encoder)
        probe = torch.zeros(1, *self.encoder.image_size, 3, dtype=torch.uint8)
        self.grid = tuple(self.encoder.encode_patch_tokens(probe).shape[1:])  # (h, w, C)
        h, w, c = self.grid
        self.pool = nn.Sequential(
            nn.Conv2d(c * frame_stack, channels, 1), nn.GELU(),
            nn.Conv2d(channels, channels, 3, padding=1), nn.GELU(),
            nn.Conv2d(channels, channels, 3, padding=1), nn.GELU(),
            nn.Flatten(), nn.Linear(channels * h * w, out_dim), nn.GELU(),
        )
        self.frame_stack = frame_stack
        self.out_dim = out_dim

    @torch.no_grad()
    def frame_inputs(self, frames: torch.Tensor) -> torch.Tensor:
        return self.encoder.encode_patch_tokens(frames)

    def forward(self, stacked: torch.Tensor) -> torch.Tensor:
        n, s = stacked.shape[:2]
        if s != self.frame_stack or tuple(stacked.shape[2:]) != self.grid:
            expected = ", ".join(map(str, self.grid))
            raise ValueError(
                f"frozen_patch_tokens expects [N, {self.frame_stack}, {expected}] patch tokens, "
                f"got {list(stacked.shape)} (is data.features a patch-token cache of this encoder? "
                "arp label --caches.patch_tokens <name> writes one)"
            )
        grid = stacked.float().permute(0, 1, 4, 2, 3).reshape(n, s * self.grid[2], *self.grid[:2])
        return self.pool(grid)
