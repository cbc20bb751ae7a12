"""Contrastive pretraining of the mini-CLIP on the synthetic captioned corpus.

``arp fit --config configs/pretrain/mini_clip.yaml`` trains an open_clip architecture
(``MiniCLIP-64``) with open_clip's symmetric InfoNCE loss (:class:`open_clip.ClipLoss`)
through the encoder's own preprocessing, reports held-out image-to-text retrieval
(R@1, R@5; a caption counts as found when its text equals the scene's caption), and at
the end of fitting exports the weights as an open_clip state dict that the ``mini_clip``
encoder loads (``checkpoint: <path>``). :func:`ensure_mini_clip_checkpoint` builds that
file on first use and reuses it afterwards.
"""

from __future__ import annotations

import os
from pathlib import Path

import lightning as L
import torch
from open_clip import ClipLoss
from torch.utils.data import DataLoader, Dataset
from torchmetrics.retrieval import RetrievalHitRate

from arp_lightning.data.corpus import FRAME_SIZE, captioned_scene
from arp_lightning.encoder import EncoderError
from plugins.encoders.mini_clip import ARCHITECTURE, DEFAULT_CHECKPOINT
from plugins.encoders.openclip import OpenClipEncoder

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = REPO_ROOT / "configs" / "pretrain" / "mini_clip.yaml"
RECALL_AT = (1, 5)


class CaptionedScenes(Dataset):
    """``size`` scenes of the corpus with ``seed``: (uint8 frame [H, W, 3], caption)."""

    def __init__(self, seed: int, size: int, frame_size: int = FRAME_SIZE) -> None:
        self.seed, self.size, self.frame_size = seed, size, frame_size

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, index: int) -> tuple[torch.Tensor, str]:
        frame, text = captioned_scene(self.seed, index, self.frame_size)
        return torch.from_numpy(frame), text


def collate(batch: list[tuple[torch.Tensor, str]]) -> tuple[torch.Tensor, list[str]]:
    frames, texts = zip(*batch, strict=True)
    return torch.stack(frames), list(texts)


class CaptionedScenesDataModule(L.LightningDataModule):
    """Train scenes from ``seed``, held-out scenes from ``seed + 1`` (never overlapping)."""

    def __init__(
        self,
        seed: int = 0,
        train_size: int = 1_000_000,
        val_size: int = 512,
        batch_size: int = 128,
        num_workers: int = 0,
        frame_size: int = FRAME_SIZE,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.train_set = CaptionedScenes(seed, train_size, frame_size)
        self.val_set = CaptionedScenes(seed + 1, val_size, frame_size)

    def _loader(self, dataset: Dataset, shuffle: bool) -> DataLoader:
        h = self.hparams
        return DataLoader(dataset, batch_size=h.batch_size, shuffle=shuffle,
                          num_workers=h.num_workers, collate_fn=collate,
                          persistent_workers=h.num_workers > 0)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_set, shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set, shuffle=False)


def image_to_text_retrieval(
    image_emb: torch.Tensor, text_emb: torch.Tensor, texts: list[str], top_k: int
) -> torch.Tensor:
    """R@k: the share of images whose own caption (by text) is among the k most similar."""
    n = len(texts)
    sims = image_emb @ text_emb.T
    ids = {t: i for i, t in enumerate(dict.fromkeys(texts))}
    caption_ids = torch.tensor([ids[t] for t in texts])
    relevant = caption_ids[:, None] == caption_ids[None, :]
    indexes = torch.arange(n)[:, None].expand(n, n)
    metric = RetrievalHitRate(top_k=top_k)
    return metric(sims.flatten().float(), relevant.flatten(), indexes=indexes.flatten())


class MiniClipPretrain(L.LightningModule):
    """CLIP pretraining (open_clip's ClipLoss) of an open_clip architecture from scratch."""

    def __init__(
        self,
        architecture: str = ARCHITECTURE,
        lr: float = 1e-3,
        weight_decay: float = 0.1,
        warmup_steps: int = 50,
        seed: int = 0,
        export_path: str | None = DEFAULT_CHECKPOINT,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.encoder = OpenClipEncoder(architecture, pretrained=None, seed=seed)
        self.encoder.model.train().requires_grad_(True)
        self.loss = ClipLoss()
        self._val: list[tuple[torch.Tensor, torch.Tensor, list[str]]] = []

    def features(self, frames: torch.Tensor, texts: list[str]):
        """Unit image and text embeddings through the encoder's own preprocessing."""
        model = self.encoder.model
        pixels = self.encoder.preprocess(frames)
        tokens = self.encoder.tokenize(texts).to(self.device)
        return model.encode_image(pixels, normalize=True), model.encode_text(tokens, normalize=True)

    def training_step(self, batch, batch_idx: int) -> torch.Tensor:
        frames, texts = batch
        image_emb, text_emb = self.features(frames, texts)
        logit_scale = self.encoder.model.logit_scale.exp()
        loss = self.loss(image_emb, text_emb, logit_scale)
        self.log("train/loss", loss, prog_bar=True, batch_size=len(texts))
        self.log("train/logit_scale", logit_scale, batch_size=len(texts))
        return loss

    def on_train_batch_end(self, outputs, batch, batch_idx: int) -> None:
        with torch.no_grad():  # CLIP clamps the learned temperature at 100
            self.encoder.model.logit_scale.clamp_(0, torch.log(torch.tensor(100.0)))

    def validation_step(self, batch, batch_idx: int) -> None:
        frames, texts = batch
        image_emb, text_emb = self.features(frames, texts)
        self._val.append((image_emb.cpu(), text_emb.cpu(), texts))
        loss = self.loss(image_emb, text_emb, self.encoder.model.logit_scale.exp())
        self.log("val/loss", loss, batch_size=len(texts))

    def on_validation_epoch_end(self) -> None:
        image_emb = torch.cat([v[0] for v in self._val])
        text_emb = torch.cat([v[1] for v in self._val])
        texts = [t for v in self._val for t in v[2]]
        self._val.clear()
        for k in RECALL_AT:
            self.log(f"val/R@{k}", image_to_text_retrieval(image_emb, text_emb, texts, k),
                     prog_bar=True)

    def configure_optimizers(self):
        decay = [p for n, p in self.named_parameters() if p.ndim >= 2 and "embedding" not in n]
        rest = [p for n, p in self.named_parameters() if not (p.ndim >= 2 and "embedding" not in n)]
        # fused: the unfused CPU step over the 4.7 M-entry token table cost 8x more
        optimizer = torch.optim.AdamW(
            [{"params": decay, "weight_decay": self.hparams.weight_decay},
             {"params": rest, "weight_decay": 0.0}], lr=self.hparams.lr, fused=True,
        )
        total = max(int(self.trainer.estimated_stepping_batches), 1)
        warmup = min(self.hparams.warmup_steps, max(total - 1, 0))
        schedule = torch.optim.lr_scheduler.SequentialLR(
            optimizer,
            [torch.optim.lr_scheduler.LinearLR(optimizer, 1e-3, 1.0, max(warmup, 1)),
             torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, max(total - warmup, 1))],
            milestones=[warmup],
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    def on_fit_end(self) -> None:
        if self.hparams.export_path and self.trainer.is_global_zero:
            export_open_clip_weights(self.encoder.model, self.hparams.export_path)


def export_open_clip_weights(model: torch.nn.Module, path: str | os.PathLike) -> Path:
    """Save an open_clip state dict (``torch.load(weights_only=True)``-safe), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    torch.save({k: v.detach().cpu() for k, v in model.state_dict().items()}, tmp)
    os.replace(tmp, path)
    print(f"mini-CLIP weights exported to {path}")
    return path


def ensure_mini_clip_checkpoint(
    checkpoint: str | os.PathLike | None = None, config: str | os.PathLike = DEFAULT_CONFIG
) -> Path:
    """The mini-CLIP checkpoint: ``checkpoint`` if given, else the cached one, built if missing.

    Building runs ``arp fit --config <config>``, whose model exports to ``DEFAULT_CHECKPOINT``
    (``runs/pretrain/mini_clip/mini_clip.pt`` under the working directory).
    """
    if checkpoint is not None:
        if not Path(checkpoint).is_file():
            raise EncoderError(f"mini-CLIP checkpoint {checkpoint} not found")
        return Path(checkpoint)
    cached = Path(DEFAULT_CHECKPOINT)
    if not cached.is_file():
        from arp_lightning.cli import ArpLightningCLI

        print(f"arp: pretraining the mini-CLIP once ({config}); cached at {cached}")
        ArpLightningCLI.run(["fit", "--config", str(config),
                             "--model.init_args.export_path", str(cached)])
    return cached
