"""The paper's reward: scale * cos(f_vis(o_t), f_txt(x)) (section 3.1, eq. 1)."""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F

from arp_lightning.registry import REWARDS
from arp_lightning.reward import Reward

CLIP_LOGIT_SCALE = 100.0


def cosine_reward(image_emb: torch.Tensor, text_emb: torch.Tensor, scale: float) -> torch.Tensor:
    """r_t = scale * <f_vis(o_t), f_txt(x)> / (|f_vis(o_t)| |f_txt(x)|)."""
    return scale * F.cosine_similarity(image_emb, text_emb, dim=-1)


@REWARDS.register("cosine")
class CosineReward(Reward):
    """Cosine similarity of image and instruction embeddings, times ``scale`` (CLIP's 100)."""

    name = "cosine"
    target = "text"

    def __init__(self, scale: float = CLIP_LOGIT_SCALE) -> None:
        self.scale = float(scale)

    def score(self, image_emb: torch.Tensor, target_emb: torch.Tensor) -> torch.Tensor:
        return cosine_reward(image_emb, target_emb, self.scale)

    def config(self) -> dict[str, Any]:
        return {"scale": self.scale}
