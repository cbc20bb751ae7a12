"""The optimizer the policies and the world models train with (paper, appendix A: AdamW,
linear warmup and cosine decay), shared by ARP-DT, ARP-RSSM, the multi-view autoencoder and
the mini-CLIP's pretraining.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import lightning.pytorch as pl
import torch


@dataclass(frozen=True)
class Optimization:
    """AdamW's learning rate and weight decay, reached after ``warmup_steps`` of linear
    warmup and then decayed along a cosine to 0 at the fit's last step.

    Args:
        lr: the peak learning rate.
        weight_decay: AdamW's decoupled weight decay.
        warmup_steps: optimizer steps of linear warmup.
    """

    lr: float = 5e-4
    weight_decay: float = 5e-5
    warmup_steps: int = 100


def warmup_cosine(step: int, warmup_steps: int, total_steps: int) -> float:
    """Learning-rate factor: linear warmup, then cosine decay to 0 at ``total_steps``."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    progress = (step - warmup_steps) / max(1, total_steps - warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def adamw_warmup_cosine(module: pl.LightningModule, optim: Optimization,
                        **adamw: Any) -> dict[str, Any]:
    """``configure_optimizers``'s answer: AdamW over the trainable parameters, its learning
    rate stepped by :func:`warmup_cosine` over the fit's optimizer steps."""
    params = [p for p in module.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=optim.lr, weight_decay=optim.weight_decay, **adamw)
    total = max(1, int(module.trainer.estimated_stepping_batches))
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: warmup_cosine(step, min(optim.warmup_steps, total), total)
    )
    return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}
