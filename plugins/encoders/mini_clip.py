"""The project-pretrained mini-CLIP: an open_clip architecture (MiniCLIP-64.json, 64x64 input).

It uses the same code path as ViT-B-16; its weights come from contrastive pretraining on the
synthetic captioned corpus (``arp fit --config configs/pretrain/mini_clip.yaml``, see
:mod:`arp_lightning.models.clip_pretrain`), which stands in for web pretraining.
"""

from __future__ import annotations

from pathlib import Path

import open_clip

from arp_lightning.encoder import EncoderError
from arp_lightning.registry import ENCODERS
from plugins.encoders.openclip import OpenClipEncoder

ARCHITECTURE = "MiniCLIP-64"
CONFIG_FILE = Path(__file__).with_name(f"{ARCHITECTURE}.json")
DEFAULT_CHECKPOINT = "runs/pretrain/mini_clip/mini_clip.pt"

open_clip.add_model_config(CONFIG_FILE)


@ENCODERS.register("mini_clip")
def mini_clip(
    checkpoint: str | None = DEFAULT_CHECKPOINT,
    *,
    seed: int = 0,
    device: str = "cpu",
    precision: str = "float32",
    batch_size: int = 256,
) -> OpenClipEncoder:
    """The mini-CLIP (64x64 ViT + small text transformer); ``checkpoint: null`` = random weights."""
    if checkpoint is not None and not Path(checkpoint).is_file():
        raise EncoderError(
            f"encoder.checkpoint: mini-CLIP checkpoint {checkpoint} not found; build it with "
            "`arp fit --config configs/pretrain/mini_clip.yaml` (or "
            "arp_lightning.models.clip_pretrain.ensure_mini_clip_checkpoint()), or set "
            "checkpoint: null for random weights"
        )
    return OpenClipEncoder(
        ARCHITECTURE, checkpoint, seed=seed, device=device, precision=precision,
        batch_size=batch_size,
    )
