"""Contrastive pretraining of the mini-CLIP on the synthetic captioned corpus.

``arp fit --config configs/pretrain/mini_clip.yaml`` trains an open_clip architecture from
scratch (built through the encoder registry's ``open_clip`` plugin, so it uses the encoder's
own preprocessing) with open_clip's symmetric InfoNCE loss (:class:`open_clip.ClipLoss`) on
batches of whole scene groups (:mod:`arp_lightning.data.corpus`: the same layout with the
agent at graded distances, hard negatives for one another). Validation reports held-out
image-to-text retrieval (R@1, R@5; a caption counts as found when its text equals the
scene's caption) and a progress probe: per held-out group, the Spearman correlation between
an image's similarity to "collect the <focus object>" and minus the agent's distance to it.
At the end of fitting the weights are exported as an open_clip state dict that the
``mini_clip`` encoder loads (``checkpoint: <path>``); a killed run resumes from its last
step checkpoint with ``--ckpt_path last``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import lightning as L
import numpy as np
import torch
from open_clip import ClipLoss
from safetensors.torch import load_file, save_file
from torch.utils.data import DataLoader, Dataset
from torchmetrics.functional import spearman_corrcoef
from torchmetrics.retrieval import RetrievalHitRate

from arp_lightning.data.corpus import FRAME_SIZE, GROUP_SIZE, scene_group, scene_group_facts
from arp_lightning.encoder import build_encoder

RECALL_AT = (1, 5)
PROBE_GROUPS, PROBE_GROUP_SIZE = 64, 8


class CaptionedSceneGroups(Dataset):
    """``size`` scene groups of the corpus with ``seed``: (frames uint8 [K, H, W, 3], captions)."""

    def __init__(self, seed: int, size: int, group_size: int = GROUP_SIZE,
                 frame_size: int = FRAME_SIZE) -> None:
        self.seed, self.size, self.group_size, self.frame_size = seed, size, group_size, frame_size

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, index: int) -> tuple[torch.Tensor, list[str]]:
        group = scene_group(self.seed, index, self.group_size, self.frame_size)
        return torch.from_numpy(np.stack([f for f, _ in group])), [t for _, t in group]


def collate(batch: list[tuple[torch.Tensor, list[str]]]) -> tuple[torch.Tensor, list[str]]:
    """Whole groups side by side: frames [B * K, H, W, 3] and their B * K captions."""
    return torch.cat([f for f, _ in batch]), [t for _, texts in batch for t in texts]


class CaptionedScenesDataModule(L.LightningDataModule):
    """Train groups from ``seed``; held-out single scenes from ``seed + 1`` (retrieval) and
    held-out groups from ``seed + 2`` (the progress probe). ``batch_size`` counts scenes."""

    def __init__(
        self,
        seed: int = 0,
        train_size: int = 1_000_000,
        val_size: int = 512,
        batch_size: int = 128,
        group_size: int = GROUP_SIZE,
        num_workers: int = 0,
        frame_size: int = FRAME_SIZE,
    ) -> None:
        super().__init__()
        if group_size < 1 or batch_size % group_size:
            raise ValueError(f"data.batch_size: {batch_size} is not a multiple of "
                             f"data.group_size ({group_size})")
        self.save_hyperparameters()
        self.train_set = CaptionedSceneGroups(seed, train_size, group_size, frame_size)
        self.val_set = CaptionedSceneGroups(seed + 1, val_size, 1, frame_size)

    def train_dataloader(self) -> DataLoader:
        h = self.hparams
        return DataLoader(self.train_set, batch_size=h.batch_size // h.group_size, shuffle=True,
                          num_workers=h.num_workers, collate_fn=collate,
                          persistent_workers=h.num_workers > 0)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.val_set, batch_size=self.hparams.batch_size, collate_fn=collate)


def progress_probe(seed: int, groups: int = PROBE_GROUPS, size: int = PROBE_GROUP_SIZE,
                   frame_size: int = FRAME_SIZE):
    """Held-out groups as (frames [G, K, H, W, 3], "collect the <focus>" texts [G],
    agent steps to the focus [G, K]); groups whose focus is out of reach are left out."""
    frames, texts, steps = [], [], []
    for g in range(groups):
        members = scene_group_facts(seed, g, size, frame_size)
        facts = members[0][1]
        distance = [m[1].steps[facts.focus] for m in members]
        if min(distance) < 0 or len(set(distance)) < 2:
            continue
        frames.append(np.stack([m[0] for m in members]))
        texts.append(f"collect the {facts.objects[facts.focus].name}")
        steps.append(distance)
    return torch.from_numpy(np.stack(frames)), texts, torch.tensor(steps, dtype=torch.float32)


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
    """CLIP pretraining (open_clip's ClipLoss) from scratch of the open_clip model of an
    encoder spec with random weights (default: the ``mini_clip`` architecture)."""

    def __init__(
        self,
        encoder: dict | None = None,
        lr: float = 1e-3,
        weight_decay: float = 0.1,
        warmup_steps: int = 50,
        seed: int = 0,
        export_path: str | None = None,
        probe_seed: int = 2,
        probe_groups: int = PROBE_GROUPS,
        init_weights: str | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        spec = dict(encoder or {"name": "mini_clip", "checkpoint": None})
        self.encoder = build_encoder(spec, seed=seed)
        if init_weights is not None:  # continued pretraining from exported weights
            self.encoder.model.load_state_dict(load_open_clip_weights(init_weights))
        self.encoder.model.train().requires_grad_(True)
        self.loss = ClipLoss()
        self._val: list[tuple[torch.Tensor, torch.Tensor, list[str]]] = []
        self._probe = None

    def features(self, frames: torch.Tensor, texts: list[str]):
        """Unit image and text embeddings through the encoder's own preprocessing."""
        model = self.encoder.model
        pixels = self.encoder.preprocess(frames.to(self.device))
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
        self.log("val/progress_spearman", self.progress_spearman(), prog_bar=True)

    @torch.no_grad()
    def progress_spearman(self) -> torch.Tensor:
        """Mean over held-out groups of Spearman(sim(image, "collect the <focus>"), -steps)."""
        if self._probe is None:
            self._probe = progress_probe(self.hparams.probe_seed, self.hparams.probe_groups)
        frames, texts, steps = self._probe
        g, k = steps.shape
        image_emb, text_emb = self.features(frames.flatten(0, 1), texts)
        sims = (image_emb.view(g, k, -1) * text_emb[:, None]).sum(-1).cpu()
        return torch.stack([spearman_corrcoef(s, -d) for s, d in zip(sims, steps,
                                                                      strict=True)]).mean()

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
            metrics = {k: float(v) for k, v in self.trainer.callback_metrics.items()}
            write_record(self.hparams.export_path, dict(self.hparams), self.global_step, metrics)


def export_open_clip_weights(model: torch.nn.Module, path: str | os.PathLike) -> Path:
    """Save an open_clip state dict (safetensors, or a ``weights_only``-safe ``torch.save``
    file for other suffixes), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    if path.suffix == ".safetensors":
        save_file(state, tmp)
    else:
        torch.save(state, tmp)
    os.replace(tmp, path)
    print(f"mini-CLIP weights exported to {path}")
    return path


def load_open_clip_weights(path: str | os.PathLike) -> dict[str, torch.Tensor]:
    """An exported open_clip state dict (safetensors or a ``torch.save`` file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model.init_weights: {path} not found")
    if path.suffix == ".safetensors":
        return load_file(path)
    return torch.load(path, map_location="cpu", weights_only=True)


def write_record(weights: str | os.PathLike, config: dict, steps: int,
                 metrics: dict[str, float]) -> Path:
    """Beside exported weights, ``<name>.json``: the fingerprint of the encoder they make
    (the config's encoder spec with ``checkpoint`` set to them), the pretraining config, the
    steps taken and the last metrics."""
    weights = Path(weights)
    spec = dict(config["encoder"] or {"name": "mini_clip"}) | {"checkpoint": str(weights)}
    record = {"weights": weights.name, "bytes": weights.stat().st_size,
              "fingerprint": build_encoder(spec).fingerprint, "steps": steps,
              "config": config, "metrics": metrics}
    path = weights.with_suffix(".json")
    path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return path
