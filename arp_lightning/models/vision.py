"""How ARP-RSSM sees (paper, appendix A, "RSSM-based policy"; appendix D): o_t's encoder,
DreamerV2's conv encoder or MV-MWM's pretrained multi-view autoencoder, and the
transposed-conv decoder that reconstructs o_t's pixels either way.

The conv encoder and decoder are DreamerV2's (Hafner et al., 2021) on 64x64 frames, pixels
scaled to [-0.5, 0.5].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from arp_lightning.models.mvmae import MAEFrameEncoder, load_mvmae

FRAME_SIZE = 64


@dataclass(frozen=True)
class Vision:
    """The frames' encoder and decoder.

    Args:
        depth: the conv encoder's and the decoder's width d (DreamerV2: 48).
        keypoints: spatial-softmax keypoints appended to the conv encoder's embedding (0:
            none, as Dreamer); image coordinates that a policy can extrapolate from where a
            flat conv embedding cannot (a cup in an unseen part of the table).
        mvmae_checkpoint: a checkpoint of the multi-view masked autoencoder
            (``arp fit --config configs/tasks/pickup_cup/mvmae.yaml``) to encode the frames with
            instead of the conv encoder (null: the conv encoder); it is read again whenever
            the model is built, so it must stay where it is.
        mvmae_finetune: train the autoencoder with the world model's loss (else frozen, as
            MV-MWM's representations are).
        mvmae_token_dim: the width each of its patch tokens is projected to.
    """

    depth: int = 32
    keypoints: int = 0
    mvmae_checkpoint: str | None = None
    mvmae_finetune: bool = False
    mvmae_token_dim: int = 8


def spatial_softmax(maps: torch.Tensor) -> torch.Tensor:
    """Feature maps [N, K, H, W] -> the expected (x, y) of each map's softmax over its
    positions, [N, 2K] in [-1, 1] (Levine et al. 2016, "End-to-End Training of Deep
    Visuomotor Policies", section 4.1; the temperature is the caller's scaling of ``maps``):
    where in the frame each feature is, as numbers that move linearly with what they find."""
    n, k, h, w = maps.shape
    attention = maps.flatten(2).softmax(-1).view(n, k, h, w)
    xs = torch.linspace(-1.0, 1.0, w, device=maps.device)
    ys = torch.linspace(-1.0, 1.0, h, device=maps.device)
    return torch.cat([(attention.sum(2) * xs).sum(-1), (attention.sum(3) * ys).sum(-1)], -1)


class ConvEncoder(nn.Module):
    """DreamerV2's image encoder: four 4x4 stride-2 convolutions (depth d, 2d, 4d, 8d) on
    S stacked 64x64 RGB frames ``[N, S, 64, 64, 3]`` uint8 -> ``[N, 32 d]``; with
    ``keypoints`` K > 0, K spatial-softmax keypoints of the second layer's 14x14 maps are
    appended (``[N, 32 d + 2 K]``)."""

    input_key = "frames"
    KEYPOINT_LAYER = 3  # index in ``net`` of the second convolution's activation

    def __init__(self, depth: int, frame_stack: int, keypoints: int = 0) -> None:
        super().__init__()
        channels = [3 * frame_stack, depth, 2 * depth, 4 * depth, 8 * depth]
        layers = []
        for c_in, c_out in zip(channels[:-1], channels[1:], strict=True):
            layers += [nn.Conv2d(c_in, c_out, 4, stride=2), nn.ELU()]
        self.net = nn.Sequential(*layers, nn.Flatten())
        self.keypoint_maps = nn.Conv2d(2 * depth, keypoints, 1) if keypoints else None
        # the softmax's learned inverse temperature (log), started sharp: at 1 the maps of
        # a fresh conv are nearly flat and every keypoint sits at the frame's centre
        self.keypoint_log_sharpness = (nn.Parameter(torch.full((keypoints, 1, 1), math.log(10.0)))
                                       if keypoints else None)
        self.out_dim = 32 * depth + 2 * keypoints

    def frame_inputs(self, frames: torch.Tensor) -> torch.Tensor:
        """The per-frame input of a uint8 frame is the frame itself."""
        return frames

    def forward(self, stacked: torch.Tensor) -> torch.Tensor:
        n, s, h, w, c = stacked.shape
        x = stacked.permute(0, 1, 4, 2, 3).reshape(n, s * c, h, w).float() / 255.0 - 0.5
        if self.keypoint_maps is None:
            return self.net(x)
        for i, layer in enumerate(self.net):
            x = layer(x)
            if i == self.KEYPOINT_LAYER:
                points = spatial_softmax(self.keypoint_maps(x)
                                         * self.keypoint_log_sharpness.exp())
        return torch.cat([x, points], -1)


class ConvDecoder(nn.Module):
    """DreamerV2's image decoder: features -> the mean of o_t, ``[N, 3, 64, 64]`` on the
    encoder's pixel scale [-0.5, 0.5]."""

    def __init__(self, feature_dim: int, depth: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(feature_dim, 32 * depth), nn.Unflatten(1, (32 * depth, 1, 1)),
            nn.ConvTranspose2d(32 * depth, 4 * depth, 5, stride=2), nn.ELU(),
            nn.ConvTranspose2d(4 * depth, 2 * depth, 5, stride=2), nn.ELU(),
            nn.ConvTranspose2d(2 * depth, depth, 6, stride=2), nn.ELU(),
            nn.ConvTranspose2d(depth, 3, 6, stride=2),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.net(features)


def frame_encoder(vision: Vision, frame_stack: int) -> ConvEncoder | MAEFrameEncoder:
    """The conv encoder, or the pretrained multi-view autoencoder's when
    ``vision.mvmae_checkpoint`` names one."""
    if vision.mvmae_checkpoint is None:
        return ConvEncoder(vision.depth, frame_stack, vision.keypoints)
    if vision.keypoints:
        raise ValueError("model.vision.keypoints are the conv encoder's; set them to 0 with "
                         "model.vision.mvmae_checkpoint")
    return MAEFrameEncoder(load_mvmae(vision.mvmae_checkpoint), frame_stack,
                           vision.mvmae_token_dim, vision.mvmae_finetune)


def frame_targets(frames: torch.Tensor) -> torch.Tensor:
    """uint8 frames [..., H, W, 3] as decoder targets [..., 3, H, W] in [-0.5, 0.5]."""
    return frames.movedim(-1, -3).float() / 255.0 - 0.5
