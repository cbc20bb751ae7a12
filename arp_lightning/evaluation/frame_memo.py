"""One encoder pass per distinct frame of a rollout.

Deployment re-measures the reward on every frame (section 3.2), and an agent that has not
found the goal keeps walking the same few cells until the 500-step limit: in a quickstart
evaluation on Maze I, 4% of the frames the encoder was asked for were distinct
(bench/RESULTS.md, "Evaluation cost"). The encoders read the frame alone and run in eval
mode, so a frame's outputs can be kept and reused; the episodes stay as long as they were.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable

import torch

Outputs = torch.Tensor | dict[str, torch.Tensor]


def frame_key(frame: torch.Tensor) -> bytes:
    """A digest of one frame's shape and pixels."""
    array = frame.cpu().numpy()
    return hashlib.blake2b(str(array.shape).encode() + array.tobytes(), digest_size=16).digest()


class FrameMemo:
    """``compute(frames)`` -> per-frame outputs (a tensor [B, ...] or a dict of them), run
    only on frames it has not seen; the first-seen frames are dropped past ``max_frames``."""

    def __init__(self, compute: Callable[[torch.Tensor], Outputs], max_frames: int = 8192):
        if max_frames < 1:
            raise ValueError(f"max_frames must be at least 1, got {max_frames}")
        self.compute, self.max_frames = compute, max_frames
        self.rows: dict[bytes, dict[str | None, torch.Tensor]] = {}

    def __call__(self, frames: torch.Tensor) -> Outputs:
        keys = [frame_key(f) for f in frames]
        new = {k: i for i, k in enumerate(keys) if k not in self.rows}
        if new:
            outputs = self.compute(frames[list(new.values())])
            named = outputs if isinstance(outputs, dict) else {None: outputs}
            for row, key in enumerate(new):
                self.rows[key] = {name: value[row].clone() for name, value in named.items()}
        batch = [self.rows[k] for k in keys]
        out = {name: torch.stack([r[name] for r in batch]) for name in batch[0]}
        while len(self.rows) > self.max_frames:
            del self.rows[next(iter(self.rows))]
        return out[None] if None in out else out
