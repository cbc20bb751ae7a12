"""What every policy on a frozen multimodal encoder shares: the encoder, kept frozen."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from torch import nn

from arp_lightning.registry import ENCODERS


class FrozenEncoderPolicy(nn.Module):
    """A policy observation encoder that reads a frozen encoder's ``encoder_output``
    (``embedding`` or ``patches``): the encoder stays in eval mode with no gradients, as
    the paper's CLIP does, whatever mode the policy is in. The DataModule reads the same
    outputs from the store's ``features/<name>`` cache (``input_key = "features"``), and
    online evaluation from the reward's encoder pass when the encoders agree."""

    input_key = "features"
    encoder_output: str

    def __init__(self, encoder: Mapping[str, Any] | str) -> None:
        super().__init__()
        self.encoder = ENCODERS.build(encoder).eval().requires_grad_(False)

    def train(self, mode: bool = True) -> FrozenEncoderPolicy:
        super().train(mode)
        self.encoder.eval()
        return self
