"""MV-MWM's multi-view masked autoencoder (Seo et al. 2023, "Multi-View Masked World Models
for Visual Robotic Manipulation", section 3.1): the representation under the paper's Pick Up
Cup world models (ARP, section 4.2 and appendix D: learned from the front and wrist cameras,
while the world model reads the front camera alone).

A ViT autoencoder over the patches of V views of one moment (view 0 the front camera, then
the store's extra views, :mod:`arp_lightning.views`). Each patch is embedded linearly, plus
a learned position embedding (where in the frame) and a learned view embedding (which
camera). :func:`view_masking` hides one whole view of each sample and ``mask_ratio`` of the
patches of every other view; the encoder reads the visible patches only, the decoder their
encodings plus a learned mask token at every hidden place, and predicts the pixels of every
patch; the loss is on the hidden patches (:func:`~arp_lightning.losses.masked_patch_loss`).
So each view must be predicted from the other: the wrist camera's close view of the gripper
from the front camera's view of the table, and the reverse.

Sized for a 2-core CPU (configs/tasks/pickup_cup/mvmae.yaml): 64 x 64 frames in 8 x 8 patches, 64
per view. Where ours is smaller than MV-MWM: a linear patch embedding instead of its
convolutional stem, and single moments instead of its video autoencoding over frame
sequences.

:class:`MAEFrameEncoder` is the world model's encoder through a pretrained autoencoder
(``ARPRSSM``'s ``vision.mvmae_checkpoint``).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence

import torch
from torch import nn

from arp_lightning.errors import ConfigError, read_checkpoint


def patchify(frames: torch.Tensor, patch_size: int) -> torch.Tensor:
    """uint8 frames [..., H, W, 3] -> patches [..., P, patch_size^2 * 3] with pixels in
    [-0.5, 0.5], row-major over the patch grid (patch 1 is right of patch 0)."""
    *lead, h, w, c = frames.shape
    p = patch_size
    x = frames.float() / 255.0 - 0.5
    x = x.reshape(*lead, h // p, p, w // p, p, c).transpose(-4, -3)  # [..., gh, gw, p, p, c]
    return x.reshape(*lead, (h // p) * (w // p), p * p * c)


def unpatchify(patches: torch.Tensor, patch_size: int) -> torch.Tensor:
    """The inverse of :func:`patchify` for square frames: [..., P, D] -> [..., 3, H, W]."""
    *lead, n, _ = patches.shape
    g, p = math.isqrt(n), patch_size
    x = patches.reshape(*lead, g, g, p, p, 3).transpose(-4, -3)
    return x.reshape(*lead, g * p, g * p, 3).movedim(-1, -3)


def view_masking(batch: int, views: int, patches: int, mask_ratio: float,
                 generator: torch.Generator | None = None) -> torch.Tensor:
    """MV-MWM's view-masking (section 3.1): per sample, one view drawn uniformly is masked
    whole, and in every other view ``round(mask_ratio * patches)`` patches drawn uniformly
    are masked. Returns ``masked`` [batch, views, patches] bool (True: hidden from the
    encoder); every sample keeps (views - 1) * (patches - round(mask_ratio * patches))
    visible patches."""
    hidden = round(mask_ratio * patches)
    if views < 2 or not 0 <= hidden < patches:
        raise ValueError(f"view masking needs two views or more and a mask_ratio in [0, 1) "
                         f"that leaves a patch visible, got {views} views, {mask_ratio}")
    ranks = torch.rand(batch, views, patches, generator=generator).argsort(-1).argsort(-1)
    masked = ranks < hidden
    masked[torch.arange(batch), torch.randint(views, (batch,), generator=generator)] = True
    return masked


def transformer(dim: int, depth: int, heads: int, mlp_ratio: int = 4) -> nn.TransformerEncoder:
    """``depth`` pre-norm ViT blocks (Dosovitskiy et al. 2021) and a final LayerNorm."""
    block = nn.TransformerEncoderLayer(dim, heads, mlp_ratio * dim, dropout=0.0,
                                       activation="gelu", batch_first=True, norm_first=True)
    return nn.TransformerEncoder(block, depth, norm=nn.LayerNorm(dim),
                                 enable_nested_tensor=False)


class MultiViewMAE(nn.Module):
    """The autoencoder; ``views`` names the cameras in the order of the frames it gets
    (``front`` first)."""

    def __init__(self, views: Sequence[str] = ("front", "wrist"), image_size: int = 64,
                 patch_size: int = 8, dim: int = 128, depth: int = 4, heads: int = 4,
                 decoder_dim: int = 64, decoder_depth: int = 2, decoder_heads: int = 4) -> None:
        super().__init__()
        if image_size % patch_size:
            raise ValueError(f"image_size {image_size} is not a multiple of patch_size "
                             f"{patch_size}")
        self.views, self.image_size, self.patch_size, self.dim = (
            tuple(views), image_size, patch_size, dim)
        self.num_patches = (image_size // patch_size) ** 2
        pixels = patch_size * patch_size * 3
        self.patch_embed = nn.Linear(pixels, dim)
        self.position = nn.Parameter(0.02 * torch.randn(self.num_patches, dim))
        self.view_embed = nn.Parameter(0.02 * torch.randn(len(self.views), dim))
        self.encoder = transformer(dim, depth, heads)
        self.decoder_embed = nn.Linear(dim, decoder_dim)
        self.mask_token = nn.Parameter(torch.zeros(decoder_dim))
        self.decoder_position = nn.Parameter(0.02 * torch.randn(self.num_patches, decoder_dim))
        self.decoder_view = nn.Parameter(0.02 * torch.randn(len(self.views), decoder_dim))
        self.decoder = transformer(decoder_dim, decoder_depth, decoder_heads)
        self.head = nn.Linear(decoder_dim, pixels)

    def tokens(self, patches: torch.Tensor) -> torch.Tensor:
        """Patches [B, V', P, D] of the first V' views -> their input tokens [B, V', P, dim]."""
        return self.patch_embed(patches) + self.position + self.view_embed[:patches.shape[-3], None]

    def encode(self, patches: torch.Tensor, masked: torch.Tensor) -> torch.Tensor:
        """The visible patches of [B, V, P, D] (``masked`` False) -> their encodings
        [B, n, dim], in (view, patch) order."""
        return self.encoder(self.tokens(patches)[~masked].reshape(len(patches), -1, self.dim))

    def decode(self, latent: torch.Tensor, masked: torch.Tensor) -> torch.Tensor:
        """Encodings of the visible patches, mask tokens at the hidden places -> the pixels
        of every patch [B, V, P, D]."""
        b, v, p = masked.shape
        x = self.mask_token.expand(b, v, p, -1).clone()
        x[~masked] = self.decoder_embed(latent).flatten(0, 1)
        x = x + self.decoder_position + self.decoder_view[:, None]
        return self.head(self.decoder(x.flatten(1, 2))).reshape(b, v, p, -1)

    def forward(self, frames: torch.Tensor,
                masked: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """uint8 frames [B, V, H, W, 3] and ``masked`` [B, V, P] -> the predicted and the
        true patches, both [B, V, P, D]."""
        target = patchify(frames, self.patch_size)
        return self.decode(self.encode(target, masked), masked), target

    def embed(self, frames: torch.Tensor) -> torch.Tensor:
        """The representation a single-view world model reads (MV-MWM, section 3.2): uint8
        front frames [N, H, W, 3], every patch visible -> tokens [N, P, dim]."""
        tokens = self.tokens(patchify(frames, self.patch_size)[:, None])
        return self.encoder(tokens.flatten(1, 2))


def load_mvmae(checkpoint: str) -> MultiViewMAE:
    """The autoencoder of a checkpoint of ``arp fit --config configs/tasks/pickup_cup/mvmae.yaml``
    (:class:`~arp_lightning.models.mvmae_pretrain.MVMAEPretraining`)."""
    field = "model.vision.mvmae_checkpoint"
    saved = read_checkpoint(checkpoint, field)
    state = {key.removeprefix("mae."): value for key, value in saved.get("state_dict", {}).items()
             if key.startswith("mae.")}
    if not state:
        raise ConfigError(f"{field}: {checkpoint} holds no multi-view masked autoencoder (a "
                          "checkpoint of `arp fit --config configs/tasks/pickup_cup/mvmae.yaml`)")
    hparams = saved["hyper_parameters"]
    mae = MultiViewMAE(**{name: hparams[name]
                          for name in inspect.signature(MultiViewMAE).parameters})
    mae.load_state_dict(state)
    return mae


class MAEFrameEncoder(nn.Module):
    """The world model's encoder of o_t through a pretrained :class:`MultiViewMAE` (MV-MWM,
    section 3.2: a world model on the autoencoder's representation, of the front camera alone
    in single-view control, as the ARP paper runs it): S stacked uint8 front frames
    [N, S, H, W, 3] -> each frame's patch tokens, every patch visible, each projected to
    ``token_dim`` and concatenated in patch order (so the embedding keeps where in the frame
    each token is) -> [N, S * P * token_dim].

    The autoencoder stays frozen, as MV-MWM's world model learns on frozen representations;
    with ``finetune`` the world model's loss trains it too. It has neither dropout nor batch
    statistics, so train and eval mode compute the same."""

    input_key = "frames"

    def __init__(self, mae: MultiViewMAE, frame_stack: int, token_dim: int,
                 finetune: bool = False) -> None:
        super().__init__()
        self.mae, self.finetune = mae, finetune
        self.mae.requires_grad_(finetune)
        self.project = nn.Linear(mae.dim, token_dim)
        self.out_dim = frame_stack * mae.num_patches * token_dim

    def frame_inputs(self, frames: torch.Tensor) -> torch.Tensor:
        """The per-frame input of a uint8 frame is the frame itself."""
        return frames

    def forward(self, stacked: torch.Tensor) -> torch.Tensor:
        with torch.set_grad_enabled(self.finetune and torch.is_grad_enabled()):
            tokens = self.mae.embed(stacked.flatten(0, 1))
        return self.project(tokens).reshape(len(stacked), -1)
