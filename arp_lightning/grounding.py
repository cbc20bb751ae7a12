"""Grounded patches and the agent-centred image embedding (issue: a reward that knows where
the instructed object is).

CLIP's global image embedding says what is in a frame, not what is near the agent: in a maze
the frames of one layout with the agent anywhere are almost the same vector, so the reward
cos(f_vis(o_t), f_txt(x)) of section 3.1 cannot rise as the agent nears the goal. The vision
tower's last-block patch tokens keep where things are; through the tower's own head
(``ln_post`` and the projection, as for the class token) each becomes a joint-space
embedding e_j that pretraining grounds (:func:`arp_lightning.losses.patch_grounding_loss`).
An agent-locating head gives a distribution a over the patches; the agent-centred embedding
pools the unit patch embeddings with weights that fall with distance from the agent:

    w_j = sum_i a_i exp(-|p_j - p_i|^2 / (2 s^2)),    c = sum_j w_j e_j / |e_j| / sum_j w_j

(p_j the patch's grid position, s the width in patches), and the image embedding the reward
reads blends it with the global one: z = (1 - lambda) g / |g| + lambda c / |c|.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

# Exported weights hold the agent-locating head (a linear layer over the last-block patch
# tokens) beside the open_clip state dict under this prefix.
LOCATOR_PREFIX = "agent_locator."


def patch_embeddings(visual: torch.nn.Module, tokens: torch.Tensor) -> torch.Tensor:
    """e_j: the last-block patch tokens [B, h, w, C] through the vision tower's ``ln_post``
    and projection -> [B, h, w, D] (MaskCLIP-style: the head the class token goes through)."""
    x = visual.ln_post(tokens)
    return x @ visual.proj if visual.proj is not None else x


def agent_centred_weights(agent_logits: torch.Tensor, width: float) -> torch.Tensor:
    """w_j = sum_i a_i exp(-|p_j - p_i|^2 / 2 s^2) [B, h, w], a = softmax of the locating
    head's logits [B, h, w] over the patches, s = ``width`` in patches."""
    b, h, w = agent_logits.shape
    a = agent_logits.flatten(1).softmax(-1)
    rows, cols = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    grid = torch.stack([rows.flatten(), cols.flatten()], 1).to(agent_logits)
    kernel = torch.exp(-torch.cdist(grid, grid).pow(2) / (2 * width**2))
    return (a @ kernel).view(b, h, w)


def agent_centred_pool(patch_emb: torch.Tensor, agent_logits: torch.Tensor,
                       width: float) -> torch.Tensor:
    """c = sum_j w_j e_j / |e_j| / sum_j w_j [B, D] of patch embeddings [B, h, w, D]."""
    weights = agent_centred_weights(agent_logits, width).flatten(1)
    unit = F.normalize(patch_emb.flatten(1, 2), dim=-1)
    return (weights[..., None] * unit).sum(1) / weights.sum(1, keepdim=True)


def agent_centred_embedding(global_emb: torch.Tensor, centred: torch.Tensor,
                            weight: float) -> torch.Tensor:
    """z = (1 - lambda) g / |g| + lambda c / |c| [B, D]."""
    return ((1.0 - weight) * F.normalize(global_emb, dim=-1)
            + weight * F.normalize(centred, dim=-1))
