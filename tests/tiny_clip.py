"""Random mini-CLIP weights as v4 is exported: the open_clip state dict and a locating head."""

from pathlib import Path

import torch

from arp_lightning.models.clip_pretrain import export_open_clip_weights
from arp_lightning_plugins.encoders.mini_clip import mini_clip


def located_weights(path: Path) -> Path:
    """Random weights with a random agent-locating head at ``path`` (.safetensors): the
    mini_clip encoder built on them has patch embeddings and the agent-centred default."""
    torch.manual_seed(0)
    return export_open_clip_weights(mini_clip(None).model, path, locator=torch.nn.Linear(128, 1))
