"""GC-DT's reward: minus the distance of a frame's image embedding to the goal frame's."""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F

from arp_lightning.registry import REWARDS
from arp_lightning.reward import Reward


def goal_image_reward(
    image_emb: torch.Tensor, goal_emb: torch.Tensor, normalize: bool
) -> torch.Tensor:
    """r_t = -|f_vis(o_t) - f_vis(o_goal)|_2, on unit-normalized embeddings if ``normalize``."""
    if normalize:
        image_emb, goal_emb = F.normalize(image_emb, dim=-1), F.normalize(goal_emb, dim=-1)
    return -torch.linalg.vector_norm(image_emb - goal_emb, dim=-1)


@REWARDS.register("goal_image")
class GoalImageReward(Reward):
    """Minus the L2 distance between image embeddings of the frame and the goal frame."""

    name = "goal_image"
    target = "image"

    def __init__(self, normalize: bool = False) -> None:
        self.normalize = bool(normalize)

    def score(self, image_emb: torch.Tensor, target_emb: torch.Tensor) -> torch.Tensor:
        return goal_image_reward(image_emb, target_emb, self.normalize)

    def config(self) -> dict[str, Any]:
        return {"normalize": self.normalize}
