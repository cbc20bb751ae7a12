"""Does a return-conditioned policy read its return? (issue 22 item 5)

ARP's test-time guidance reaches the Decision Transformer through R_t alone (paper section
3.2: the return-to-go is re-measured with the multimodal reward at every step). If the
action distribution hardly moves when R_t does, ARP-DT plays as the text-conditioned
baseline whatever the reward says. For each run folder given (``checkpoints/final.ckpt``,
else ``last.ckpt``, of a return-conditioned policy), on its DataModule's validation windows
(held-out levels of the training distribution; never the test envs), this measures the mean
total-variation distance between the policy's action distributions at the last step of each
window under the true returns-to-go and under

- ``permuted``: another window's returns (the rows shuffled),
- ``shifted``: the returns plus one standard deviation of the windows' returns,

and how often the most likely action changes. For scale, ``frame``: the same window with
another window's observations and the true returns (how much the frame moves it).

  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_return_sensitivity.py \\
      runs/experiments/paper_main/learn/*/arp_dt*/seed_* --windows 2048
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.models.arp_dt import ARPDecisionTransformer


def action_probs(policy: ARPDecisionTransformer, batch: dict[str, torch.Tensor],
                 chunk: int = 256) -> torch.Tensor:
    """The policy's action distribution at the last step of each window [B, A]."""
    out = []
    with torch.no_grad():
        for a in range(0, len(batch["actions"]), chunk):
            part = {k: v[a : a + chunk] for k, v in batch.items()}
            out.append(policy.forward_batch(part)["action_logits"][:, -1].softmax(-1))
    return torch.cat(out)


def checkpoint_of(run: Path) -> Path:
    """A run folder's ``checkpoints/final.ckpt``, else its ``last.ckpt``."""
    for name in ("final.ckpt", "last.ckpt"):
        if (path := run / "checkpoints" / name).is_file():
            return path
    raise SystemExit(f"{run}: no checkpoints/final.ckpt or last.ckpt")


def compare(base: torch.Tensor, other: torch.Tensor) -> dict[str, float]:
    return {"tv": float(0.5 * (base - other).abs().sum(-1).mean()),
            "argmax_changed": float((base.argmax(-1) != other.argmax(-1)).float().mean())}


def sensitivity(checkpoint: Path, windows: int) -> dict[str, dict[str, float]]:
    data = torch.load(checkpoint, map_location="cpu", weights_only=False)[
        "datamodule_hyper_parameters"]
    policy = ARPDecisionTransformer.load_from_checkpoint(checkpoint, map_location="cpu").eval()
    dataset = TrajectoryWindows(data["val"], data["label"], data.get("features"),
                                data.get("context_length", 4), data.get("frame_stack", 1))
    rng = np.random.default_rng(0)
    index = rng.choice(len(dataset), size=min(windows, len(dataset)), replace=False)
    batch = dataset.__getitems__(sorted(index.tolist()))
    order = torch.from_numpy(rng.permutation(len(index)))
    inputs = "features" if "features" in batch else "frames"
    base = action_probs(policy, batch)
    returns = batch["returns"]
    return {
        "permuted": compare(base, action_probs(policy, {**batch, "returns": returns[order]})),
        "shifted": compare(base, action_probs(policy, {**batch, "returns": returns
                                                       + returns[batch["mask"]].std()})),
        "frame": compare(base, action_probs(policy, {**batch, inputs: batch[inputs][order]})),
    }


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
    print("\n| dataset | method | TV permuted R | argmax changed | TV shifted R | argmax changed "
          "| TV other frame | argmax changed |\n|---|---|---|---|---|---|---|---|")
    for key in sorted({(r["dataset"], r["method"]) for r in rows}):
        group = [r for r in rows if (r["dataset"], r["method"]) == key]
        cells = [f"{np.mean([r[kind][m] for r in group]):.3f}"
                 for kind in ("permuted", "shifted", "frame") for m in ("tv", "argmax_changed")]
        print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
