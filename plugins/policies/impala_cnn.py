"""IMPALA-style CNN observation encoder for the policy (Espeholt et al., 2018), on pixels."""

from __future__ import annotations

import torch
from torch import nn

from arp_lightning.registry import POLICIES


class _ResidualBlock(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv0 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv1(torch.relu(self.conv0(torch.relu(x))))


class _ConvSequence(nn.Sequential):
    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(
            nn.Conv2d(in_channels, out_channels, 3, padding=1),
            nn.MaxPool2d(3, stride=2, padding=1),
            _ResidualBlock(out_channels),
            _ResidualBlock(out_channels),
        )


@POLICIES.register("impala_cnn")
class ImpalaCNN(nn.Module):
    """A small trainable CNN on stacked RGB frames: conv sequences, residual blocks, linear.

    ``frame_inputs`` keeps the raw ``uint8`` frames; ``forward`` takes ``[N, S, H, W, 3]``
    (S stacked frames) and returns ``[N, out_dim]``.
    """

    input_key = "frames"

    def __init__(
        self,
        frame_stack: int = 1,
        channels: tuple[int, ...] = (16, 32, 32),
        out_dim: int = 256,
        pooled_size: int = 8,
    ) -> None:
        super().__init__()
        stacks, c = [], 3 * frame_stack
        for width in channels:
            stacks.append(_ConvSequence(c, width))
            c = width
        self.body = nn.Sequential(*stacks, nn.ReLU(), nn.AdaptiveAvgPool2d(pooled_size))
        self.head = nn.Linear(c * pooled_size * pooled_size, out_dim)
        self.frame_stack = frame_stack
        self.out_dim = out_dim

    def frame_inputs(self, frames: torch.Tensor) -> torch.Tensor:
        return frames

    def forward(self, stacked: torch.Tensor) -> torch.Tensor:
        n, s, h, w, c = stacked.shape
        if s != self.frame_stack or c != 3:
            raise ValueError(
                f"impala_cnn expects [N, {self.frame_stack}, H, W, 3] frames, got "
                f"{list(stacked.shape)}"
            )
        x = stacked.permute(0, 1, 4, 2, 3).reshape(n, s * c, h, w).float() / 255.0
        return torch.relu(self.head(self.body(x).flatten(1)))
