"""The synthetic captioned corpus as batches for the mini-CLIP's contrastive pretraining
(:mod:`arp_lightning.models.clip_pretrain`): whole scene groups of
:mod:`arp_lightning.corpus` (the same layout with the agent at graded distances, hard
negatives for one another), each scene with its caption, where its agent is and what each
of its patches shows.
"""

from __future__ import annotations

from typing import NamedTuple

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from arp_lightning.corpus import (
    FRAME_SIZE,
    GROUP_SIZE,
    REGION_TEXTS,
    group_caption,
    scene_group_facts,
)
from arp_lightning.data.resumable_shuffle import ResumableShuffle

PATCH_GRID = 8  # the mini-CLIP's 64 x 64 input in 8 x 8 patches


class SceneBatch(NamedTuple):
    frames: torch.Tensor  # uint8 [N, H, W, 3]
    texts: list[str]  # [N] captions
    agent_pixels: torch.Tensor  # long [N, 2], -1 where there is nothing to locate
    patch_labels: torch.Tensor  # long [N, P]: index in REGION_TEXTS of what each patch shows
    patch_things: torch.Tensor  # bool [N, P]: that is an object or an agent (not stuff)


class CaptionedSceneGroups(Dataset):
    """``size`` scene groups of the corpus with ``seed``, each a :class:`SceneBatch` of its
    ``group_size`` members, patches labelled on a ``patch_grid`` x ``patch_grid`` split."""

    def __init__(self, seed: int, size: int, group_size: int = GROUP_SIZE,
                 frame_size: int = FRAME_SIZE, patch_grid: int = PATCH_GRID) -> None:
        self.seed, self.size, self.group_size, self.frame_size = seed, size, group_size, frame_size
        self.patch_grid = patch_grid

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, index: int) -> SceneBatch:
        group = scene_group_facts(self.seed, index, self.group_size, self.frame_size)
        texts = [group_caption(self.seed, index, k, f) for k, (_, f) in enumerate(group)]
        pixels = torch.tensor([f.agent_pixel or (-1, -1) for _, f in group], dtype=torch.long)
        labels, things = zip(*(patch_targets(f.regions, self.patch_grid) for _, f in group),
                             strict=True)
        return SceneBatch(torch.from_numpy(np.stack([frame for frame, _ in group])), texts,
                          pixels, torch.stack(labels), torch.stack(things))


def patch_targets(regions, grid: int) -> tuple[torch.Tensor, torch.Tensor]:
    """A scene's patch labels as indices of :data:`REGION_TEXTS` (-1: none) and whether
    each names a thing, long / bool [grid * grid]."""
    names = regions.patch_labels(grid)
    labels = [REGION_TEXTS.index(regions.names[i]) if i >= 0 else -1 for i in names]
    things = [i >= 0 and regions.things[i] for i in names]
    return torch.tensor(labels, dtype=torch.long), torch.tensor(things, dtype=torch.bool)


def collate(batch: list[SceneBatch]) -> SceneBatch:
    """Whole groups side by side: frames [B * K, H, W, 3], their B * K captions, ..."""
    return SceneBatch(torch.cat([b.frames for b in batch]), [t for b in batch for t in b.texts],
                      *(torch.cat([getattr(b, k) for b in batch])
                        for k in ("agent_pixels", "patch_labels", "patch_things")))


class CaptionedScenesDataModule(ResumableShuffle, L.LightningDataModule):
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
        patch_grid: int = PATCH_GRID,
    ) -> None:
        super().__init__()
        if group_size < 1 or batch_size % group_size:
            raise ValueError(f"data.batch_size: {batch_size} is not a multiple of "
                             f"data.group_size ({group_size})")
        self.save_hyperparameters()
        self.train_set = CaptionedSceneGroups(seed, train_size, group_size, frame_size,
                                              patch_grid)
        self.val_set = CaptionedSceneGroups(seed + 1, val_size, 1, frame_size, patch_grid)

    def train_dataloader(self) -> DataLoader:
        h = self.hparams
        batch_size, persistent = h.batch_size // h.group_size, h.num_workers > 0
        return DataLoader(self.train_set, batch_size=batch_size,
                          sampler=self.shuffled(self.train_set, batch_size, h.num_workers),
                          num_workers=h.num_workers, collate_fn=collate,
                          persistent_workers=persistent)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.val_set, batch_size=self.hparams.batch_size, collate_fn=collate)
