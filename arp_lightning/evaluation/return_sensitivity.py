"""Does a return-conditioned policy read its return? (paper, section 3.2: ARP's test-time
guidance reaches the policy through the return-to-go R_t alone; ARP-RSSM's posterior reads
it too, appendix D.) If the action hardly moves when R_t does, ARP-DT plays as the
text-conditioned baseline, whatever the reward says.

On a policy's validation windows (held-out levels of the training distribution; never the
test envs), the action at the last step of each window under the true returns-to-go is
compared with the action under

- ``permuted``: another window's returns (the rows shuffled),
- ``shifted``: the returns plus one standard deviation of the windows' returns,

and, for scale, ``frame``: the same window with another window's observations and the true
returns. Discrete actions: the mean total-variation distance between the action
distributions (``tv``) and how often the most likely action changes (``argmax_changed``);
continuous ones (a world model's keypoint moves, clipped to the action box as deployed): the
mean Euclidean distance between the moves in action units (``l2``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.errors import ConfigError
from arp_lightning.models.arp_rssm import ARPRSSM

VARIANTS = ("permuted", "shifted", "frame")


def check_reads_return(policy: Any, ckpt: str, field: str, measure: str) -> None:
    """``measure`` (a return sweep, the return sensitivity) needs a policy conditioned on the
    return R_t (ARP-DT, GC-DT, ARP-RSSM, whose fits need a return label); InstructRL,
    GC-InstructRL and BC get one line naming ``field``."""
    conditioning = policy.hparams.get("conditioning", "return")
    if conditioning != "return":
        raise ConfigError(f"{field}: the policy of {ckpt} is conditioned on {conditioning!r}, "
                          f"not on a return R_t; {measure} needs a return-conditioned one "
                          "(ARP-DT, GC-DT, ARP-RSSM)")


def continuous(policy: Any) -> bool:
    return isinstance(policy, ARPRSSM) and policy.continuous


def last_step_actions(policy: Any, batch: dict[str, torch.Tensor],
                      chunk: int = 256) -> torch.Tensor:
    """The policy's action at the last step of each window [B, A]: its action distribution,
    or its move clipped to the action box where actions are continuous."""
    out = []
    with torch.no_grad():
        for a in range(0, len(batch["actions"]), chunk):
            part = {k: v[a : a + chunk] for k, v in batch.items()}
            if isinstance(policy, ARPRSSM):
                action = policy(part["frames"], part["returns"], part["actions"],
                                part["mask"])["action"][:, -1]
            else:
                action = policy.forward_batch(part)["action_logits"][:, -1]
            out.append(action.clamp(-1.0, 1.0) if continuous(policy) else action.softmax(-1))
    return torch.cat(out)


def action_distance(base: torch.Tensor, other: torch.Tensor, moves: bool) -> dict[str, float]:
    """How far ``other``'s actions are from ``base``'s: moves by their distance, action
    distributions by their total variation and their most likely action."""
    if moves:
        return {"l2": float((base - other).norm(dim=-1).mean())}
    return {"tv": float(0.5 * (base - other).abs().sum(-1).mean()),
            "argmax_changed": float((base.argmax(-1) != other.argmax(-1)).float().mean())}


def return_sensitivity(policy: Any, data: dict[str, Any], windows: int = 1024,
                       seed: int = 0) -> dict[str, dict[str, float]]:
    """``{permuted, shifted, frame}`` -> the action's distance on ``windows`` validation
    windows (drawn with ``seed``) of the policy's DataModule settings ``data``, a policy
    :func:`check_reads_return` lets through."""
    dataset = TrajectoryWindows(data["val"], data["label"], data.get("features"),
                                data.get("context_length", 4), data.get("frame_stack", 1))
    rng = np.random.default_rng(seed)
    index = rng.choice(len(dataset), size=min(windows, len(dataset)), replace=False)
    batch = dataset.__getitems__(sorted(index.tolist()))
    order = torch.from_numpy(rng.permutation(len(index)))
    inputs = "features" if "features" in batch else "frames"
    moves = continuous(policy)
    base = last_step_actions(policy, batch)
    returns = batch["returns"]
    varied = {
        "permuted": {**batch, "returns": returns[order]},
        "shifted": {**batch, "returns": returns + returns[batch["mask"]].std()},
        "frame": {**batch, inputs: batch[inputs][order]},
    }
    return {kind: action_distance(base, last_step_actions(policy, varied[kind]), moves)
            for kind in VARIANTS}
