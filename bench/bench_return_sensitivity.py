"""Does a return-conditioned policy read its return? (issues 22 item 5 and 23)

ARP's test-time guidance reaches the policy through R_t alone (paper section 3.2: the
return-to-go is re-measured with the multimodal reward at every step; ARP-RSSM's posterior
reads it too, appendix D). If the action hardly moves when R_t does, ARP-DT plays as the
text-conditioned baseline, and ARP-RSSM as the RSSM, whatever the reward says. For each run
folder given (``checkpoints/final.ckpt``, else ``last.ckpt``, of a return-conditioned ARP-DT
or ARP-RSSM), on its DataModule's validation windows (held-out levels of the training
distribution; never the test envs), this compares the policy's action at the last step of
each window under the true returns-to-go with its action under

- ``permuted``: another window's returns (the rows shuffled),
- ``shifted``: the returns plus one standard deviation of the windows' returns,

and, for scale, ``frame``: the same window with another window's observations and the true
returns (how much the frame moves it). Discrete actions: the mean total-variation distance
between the action distributions (``tv``) and how often the most likely action changes
(``argmax_changed``); continuous ones (a world model's keypoint moves, clipped to the action
box as deployed): the mean Euclidean distance between the moves in action units (``l2``).

  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_return_sensitivity.py \\
      runs/experiments/paper_main/learn/*/arp_dt*/seed_* --windows 2048
  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_return_sensitivity.py \\
      runs/experiments/pickup_cup_keypoints/learn/*/arp_rssm*/seed_* --windows 2048
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.stages.evaluate import load_policy


def continuous(policy) -> bool:
    return isinstance(policy, ARPRSSM) and policy.continuous


def last_step_actions(policy, batch: dict[str, torch.Tensor], chunk: int = 256) -> torch.Tensor:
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


def checkpoint_of(run: Path) -> Path:
    """A run folder's ``checkpoints/final.ckpt``, else its ``last.ckpt``."""
    for name in ("final.ckpt", "last.ckpt"):
        if (path := run / "checkpoints" / name).is_file():
            return path
    raise SystemExit(f"{run}: no checkpoints/final.ckpt or last.ckpt")


def compare(base: torch.Tensor, other: torch.Tensor, moves: bool) -> dict[str, float]:
    """How far ``other``'s actions are from ``base``'s: moves by their distance, action
    distributions by their total variation and their most likely action."""
    if moves:
        return {"l2": float((base - other).norm(dim=-1).mean())}
    return {"tv": float(0.5 * (base - other).abs().sum(-1).mean()),
            "argmax_changed": float((base.argmax(-1) != other.argmax(-1)).float().mean())}


def sensitivity(checkpoint: Path, windows: int) -> dict[str, dict[str, float]]:
    policy, data = load_policy(str(checkpoint))
    if policy.hparams.get("conditioning", "return") != "return":
        raise SystemExit(f"{checkpoint}: model.conditioning is "
                         f"{policy.hparams.conditioning!r}; it reads no return")
    dataset = TrajectoryWindows(data["val"], data["label"], data.get("features"),
                                data.get("context_length", 4), data.get("frame_stack", 1))
    rng = np.random.default_rng(0)
    index = rng.choice(len(dataset), size=min(windows, len(dataset)), replace=False)
    batch = dataset.__getitems__(sorted(index.tolist()))
    order = torch.from_numpy(rng.permutation(len(index)))
    inputs = "features" if "features" in batch else "frames"
    moves = continuous(policy)
    base = last_step_actions(policy, batch)
    returns = batch["returns"]
    variants = {
        "permuted": {**batch, "returns": returns[order]},
        "shifted": {**batch, "returns": returns + returns[batch["mask"]].std()},
        "frame": {**batch, inputs: batch[inputs][order]},
    }
    return {kind: compare(base, last_step_actions(policy, varied), moves)
            for kind, varied in variants.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run folders")
    parser.add_argument("--windows", type=int, default=2048)
    parser.add_argument("--out", type=Path, default=None, help="JSON lines of every row")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for run in args.runs:
        checkpoint = checkpoint_of(run)
        # <dataset>/<method>/seed_<n> in an experiment; the folder's own name elsewhere
        parts = run.parts[-3:] if run.name.startswith("seed_") else ("", run.name, "")
        rows.append({"dataset": parts[0], "method": parts[1], "seed": parts[2],
                     **sensitivity(checkpoint, args.windows)})
        print(json.dumps(rows[-1]), flush=True)
    if args.out:
        args.out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    kinds = ("permuted", "shifted", "frame")
    for metrics in sorted({tuple(r["frame"]) for r in rows}):  # one table per action kind
        table = [r for r in rows if tuple(r["frame"]) == metrics]
        header = [f"{m} {kind}" for kind in kinds for m in metrics]
        print("\n| dataset | method | " + " | ".join(header) + " |\n|"
              + "---|" * (2 + len(header)))
        for key in sorted({(r["dataset"], r["method"]) for r in table}):
            group = [r for r in table if (r["dataset"], r["method"]) == key]
            cells = [f"{np.mean([r[kind][m] for r in group]):.3f}"
                     for kind in kinds for m in metrics]
            print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
