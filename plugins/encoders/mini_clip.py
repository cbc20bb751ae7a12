"""The project-pretrained mini-CLIP: an open_clip architecture (MiniCLIP-v2.json, 64x64 input).

It uses the same code path as ViT-B-16; its weights come from contrastive pretraining on the
synthetic captioned corpus (``arp fit --config configs/pretrain/mini_clip.yaml``, see
:mod:`arp_lightning.models.clip_pretrain`), which stands in for web pretraining. The result
ships with the package (:data:`SHIPPED_CHECKPOINT`, with the config that made it and its
fingerprint in :data:`SHIPPED_RECORD`), so nothing is pretrained on first use.
"""

from __future__ import annotations

from pathlib import Path

import open_clip

from arp_lightning.encoder import EncoderError
from arp_lightning.registry import ENCODERS
from arp_lightning_plugins.encoders.openclip import OpenClipEncoder, read_locator

ARCHITECTURE = "MiniCLIP-v2"
HERE = Path(__file__).parent
CONFIG_FILE = HERE / f"{ARCHITECTURE}.json"
SHIPPED_CHECKPOINT = HERE / "weights" / "mini_clip_v4.safetensors"
SHIPPED_RECORD = HERE / "weights" / "mini_clip_v4.json"

# The agent-centred embedding the reward reads by default from weights with a locating head
# (the best of the designs measured on the dev levels 200000+ of the test envs;
# bench/RESULTS.md "MiniCLIP v4").
AGENT_CENTRED = {"width": 2.0, "weight": 0.75}

open_clip.add_model_config(CONFIG_FILE)


@ENCODERS.register("mini_clip")
def mini_clip(
    checkpoint: str | None = str(SHIPPED_CHECKPOINT),
    *,
    seed: int = 0,
    device: str = "cpu",
    precision: str = "float32",
    batch_size: int = 256,
    agent_centred: dict[str, float] | str | None = "auto",
) -> OpenClipEncoder:
    """The mini-CLIP (64x64 ViT + small text transformer): the shipped weights by default,
    another checkpoint of this architecture by path, or ``checkpoint: null`` for random ones.
    ``agent_centred: {width, weight}`` makes the image embedding the agent-centred blend of
    :mod:`arp_lightning.grounding` (weights with a locating head, as the shipped v4 has);
    ``auto``: the :data:`AGENT_CENTRED` blend where the weights have a locating head, else
    the global embedding; ``null``: the global embedding."""
    if checkpoint is not None and not Path(checkpoint).is_file():
        raise EncoderError(
            f"encoder.checkpoint: mini-CLIP checkpoint {checkpoint} not found; leave it out "
            "for the shipped weights, build one with `arp fit --config "
            "configs/pretrain/mini_clip.yaml`, or set checkpoint: null for random weights"
        )
    if agent_centred == "auto":
        agent_centred = AGENT_CENTRED if read_locator(checkpoint) else None
    return OpenClipEncoder(
        ARCHITECTURE, checkpoint, seed=seed, device=device, precision=precision,
        batch_size=batch_size, agent_centred=agent_centred,
    )
