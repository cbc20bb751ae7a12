"""Pretraining the multi-view masked autoencoder on the demonstrations' front and wrist
cameras (MV-MWM, Seo et al. 2023, section 3.1; ARP, appendix D: the same procedure for
ARP-RSSM and the baseline):

    arp fit --config configs/tasks/pickup_cup/mvmae.yaml

Each step masks a batch with :func:`~arp_lightning.models.mvmae.view_masking` and minimizes
:func:`~arp_lightning.losses.masked_patch_loss`. Besides the loss, training and validation
log its two parts: ``<view>_from_others``, the loss on the patches of a view masked whole
(the wrist camera predicted from the front one and the reverse), and ``masked_patches``, on
the hidden patches of the partly visible views. Validation masks with a generator seeded by
the batch's index, so its losses compare across epochs, and shows in TensorBoard
(``val/masked_inputs_reconstructions``), per sample and view, the frame, the masked input
the encoder saw and the reconstruction (the predicted pixels where patches were hidden).
The world model loads the checkpoint through ``ARPRSSM``'s ``mvmae_checkpoint``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import lightning.pytorch as pl
import torch
from torchvision.utils import make_grid

from arp_lightning.losses import masked_patch_loss
from arp_lightning.models.hyperparameters import as_group, save_plain_hyperparameters
from arp_lightning.models.mvmae import MultiViewMAE, patchify, unpatchify, view_masking
from arp_lightning.models.schedule import Optimization, adamw_warmup_cosine

MAE_OPTIMIZATION = Optimization(lr=1e-3, weight_decay=0.05, warmup_steps=100)  # MAE's decay 0.05


class MVMAEPretraining(pl.LightningModule):
    """The :class:`~arp_lightning.models.mvmae.MultiViewMAE` (its arguments: ``views`` to
    ``decoder_heads``; under ``arp fit``, ``views`` are the data's) and its training.

    Args:
        mask_ratio: the share of every partly visible view's patches that is masked (MAE's
            0.75; one other view is always masked whole).
        optim: AdamW (MAE's betas 0.9, 0.95) with linear warmup and cosine decay.
        figures: samples shown in TensorBoard.
    """

    def __init__(
        self,
        views: Sequence[str] = ("front", "wrist"),
        image_size: int = 64,
        patch_size: int = 8,
        dim: int = 128,
        depth: int = 4,
        heads: int = 4,
        decoder_dim: int = 64,
        decoder_depth: int = 2,
        decoder_heads: int = 4,
        mask_ratio: float = 0.75,
        optim: Optimization = MAE_OPTIMIZATION,
        figures: int = 4,
    ) -> None:
        super().__init__()
        save_plain_hyperparameters(self)
        self.optim = as_group(Optimization, optim)
        self.mae = MultiViewMAE(views, image_size, patch_size, dim, depth, heads, decoder_dim,
                                decoder_depth, decoder_heads)
        view_masking(1, len(views), self.mae.num_patches, mask_ratio)  # a bad ratio: one line

    def masks(self, batch: int, generator: torch.Generator | None = None) -> torch.Tensor:
        return view_masking(batch, len(self.mae.views), self.mae.num_patches,
                            self.hparams.mask_ratio, generator).to(self.device)

    def loss(self, frames: torch.Tensor, masked: torch.Tensor
             ) -> tuple[torch.Tensor, dict[str, torch.Tensor], torch.Tensor]:
        """The loss on ``frames`` [B, V, H, W, 3] masked by ``masked`` [B, V, P], its parts
        and the predicted patches."""
        prediction, target = self.mae(frames, masked)
        whole = masked.all(-1, keepdim=True).expand_as(masked)
        parts = {f"{name}_from_others": masked_patch_loss(prediction[:, v], target[:, v],
                                                          whole[:, v])
                 for v, name in enumerate(self.mae.views) if whole[:, v].any()}
        if (masked & ~whole).any():
            parts["masked_patches"] = masked_patch_loss(prediction, target, masked & ~whole)
        return masked_patch_loss(prediction, target, masked), parts, prediction

    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None) if self._trainer else None
        if dm is None:
            return
        size = self.mae.image_size
        if tuple(dm.train_store.frame_shape) != (size, size, 3):
            raise ValueError(f"data.train: {dm.hparams.train} has "
                             f"{tuple(dm.train_store.frame_shape)} frames; model.image_size "
                             f"is {size}")

    def _log_losses(self, split: str, loss: torch.Tensor, parts: Mapping[str, torch.Tensor],
                    size: int) -> None:
        self.log(f"{split}/loss", loss, prog_bar=True, batch_size=size)
        self.log_dict({f"{split}/{k}": v for k, v in parts.items()}, batch_size=size)

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        frames = batch["frames"]
        loss, parts, _ = self.loss(frames, self.masks(len(frames)))
        self._log_losses("train", loss, parts, len(frames))
        return loss

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        frames = batch["frames"]
        masked = self.masks(len(frames), torch.Generator().manual_seed(batch_idx))
        loss, parts, prediction = self.loss(frames, masked)
        self._log_losses("val", loss, parts, len(frames))
        writer = getattr(self.logger, "experiment", None)
        if batch_idx == 0 and self.trainer.is_global_zero and hasattr(writer, "add_image"):
            n = self.hparams.figures
            writer.add_image("val/masked_inputs_reconstructions",
                             reconstruction_grid(frames[:n], masked[:n], prediction[:n],
                                                 self.mae.patch_size), self.global_step)

    def configure_optimizers(self) -> dict[str, Any]:
        return adamw_warmup_cosine(self, self.optim, betas=(0.9, 0.95))


@torch.no_grad()
def reconstruction_grid(frames: torch.Tensor, masked: torch.Tensor, prediction: torch.Tensor,
                        patch_size: int) -> torch.Tensor:
    """One row per sample and, per view, three images: the frame, the masked input (hidden
    patches grey) and the reconstruction (the predicted pixels of the hidden patches, the
    visible ones as they were); [3, H', W'] in [0, 1]."""
    target = patchify(frames, patch_size)
    hidden = masked[..., None]
    images = [unpatchify(patches, patch_size) + 0.5 for patches in (
        target, torch.where(hidden, 0.0, target), torch.where(hidden, prediction, target))]
    grid = torch.stack(images, 2)  # [B, V, 3 images, 3, H, W]
    return make_grid(grid.flatten(0, 2).clamp(0, 1), nrow=3 * frames.shape[1], pad_value=1.0)
