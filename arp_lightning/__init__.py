"""arp-lightning: Adaptive Return-conditioned Policy (ARP, NeurIPS 2023) on PyTorch Lightning.

Importing the package discovers every plugin (built-in and third-party), which also
registers their environment ids with Gymnasium, so that
``gymnasium.make("arp_lightning:arp/MazeI-train-v0")`` works from a bare session.
"""

from arp_lightning.registry import (
    ENCODERS,
    ENVS,
    EXPERTS,
    POLICIES,
    REWARDS,
    discover_plugins,
)

__version__ = "0.1.0"
__all__ = ["ENCODERS", "ENVS", "EXPERTS", "POLICIES", "REWARDS", "discover_plugins"]

discover_plugins()
