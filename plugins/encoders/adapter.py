"""The fine-tuned encoder of ARP-DT+: a frozen base with CLIP-Adapters (section 3.3).

``{name: adapter, checkpoint: runs/.../finetune/best.ckpt}`` loads the adapters kept by
``arp fit --config configs/tasks/<task>/finetune.yaml`` over the base encoder they were trained
on (recorded in the checkpoint), so ``arp label`` and online evaluation use it like any
other encoder.
"""

from __future__ import annotations

from arp_lightning.models.adapter_finetuner import AdaptedEncoder
from arp_lightning.registry import ENCODERS


@ENCODERS.register("adapter")
def adapter(checkpoint: str, *, device: str = "cpu", batch_size: int = 256) -> AdaptedEncoder:
    """A fine-tuned CLIP-Adapter checkpoint over its frozen base encoder (ARP-DT+)."""
    return AdaptedEncoder.from_checkpoint(checkpoint, device=device, batch_size=batch_size)
