"""Does a return-conditioned policy read its return? (issues 22 item 5 and 23)

The measure of :mod:`arp_lightning.evaluation.return_sensitivity` (``arp
return-sensitivity``; experiments record it with ``return_sensitivity``) over many run
folders at once, as one table per action kind: for each run folder given
(``checkpoints/final.ckpt``, else ``last.ckpt``, of a return-conditioned ARP-DT or ARP-RSSM),
the action's distance on its validation windows under another window's returns
(``permuted``), the returns plus one std (``shifted``) and, for scale, another window's
frames (``frame``).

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

from arp_lightning.errors import ConfigError
from arp_lightning.evaluation.return_sensitivity import (
    VARIANTS,
    check_reads_return,
    return_sensitivity,
)
from arp_lightning.stages.evaluate import load_policy


def checkpoint_of(run: Path) -> Path:
    """A run folder's ``checkpoints/final.ckpt``, else its ``last.ckpt``."""
    for name in ("final.ckpt", "last.ckpt"):
        if (path := run / "checkpoints" / name).is_file():
            return path
    raise SystemExit(f"{run}: no checkpoints/final.ckpt or last.ckpt")


def sensitivity(checkpoint: Path, windows: int) -> dict[str, dict[str, float]]:
    policy, data = load_policy(str(checkpoint))
    try:
        check_reads_return(policy, str(checkpoint), "runs", "the return sensitivity")
    except ConfigError as exc:
        raise SystemExit(str(exc)) from None
    return return_sensitivity(policy, data, windows)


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
    kinds = VARIANTS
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
