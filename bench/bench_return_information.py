"""Does the return tell a store's episodes apart where the frame cannot? (issue 23)

A return-conditioned policy can only be steered by R_t if, in its training data, R_t says
something about the moves that the frames do not. On Pick Up Cup's mixed demonstrations
(configs/tasks/pickup_cup/data_dev_mixed.yaml: the expert's ``distractor_fraction`` of the levels
are played for the other cup) the first frame does not say which cup an episode lifts; this
measures whether the label's episode return R_0 does. For each store given it groups the
episodes by the cup the expert was drawn to lift (its ``drawn_cup``) and by whether a mistake
was drawn (:func:`draw_perturbation`, the recoveries are longer and so sum more reward), and
reports each group's R_0, the AUC of R_0 of target episodes against distractor ones (1: every
target episode's return above every distractor episode's; torchmetrics' binary AUROC), and
the share of each group whose R_0 reaches the deployment's target return (the ``--quantile``
of all R_0, as ``arp evaluate`` sets it).

  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_return_information.py \\
      data/experiments/pickup_cup_mixed_pilot/learn/pickup_cup_dev_mixed/train.h5 --label arp
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch
from torchmetrics.functional.classification import binary_auroc

from arp_lightning.registry import EXPERTS
from arp_lightning.returns import target_return
from arp_lightning.store import TrajectoryStore
from arp_lightning_plugins.experts.pickup_cup_perturbations import draw_perturbation


def auc(positives: np.ndarray, negatives: np.ndarray) -> float | None:
    """AUROC of ``positives`` against ``negatives`` (None where either is empty)."""
    if len(positives) == 0 or len(negatives) == 0:
        return None
    scores = torch.as_tensor(np.concatenate([positives, negatives]), dtype=torch.float64)
    target = torch.cat([torch.ones(len(positives)), torch.zeros(len(negatives))]).long()
    return float(binary_auroc(scores, target))


def return_information(path: str, label: str, quantile: float) -> dict:
    store = TrajectoryStore(path)
    expert = EXPERTS.build(store.provenance["expert"])  # the store's expert, as collected
    levels = store.read("episodes/level_seed")
    first = store.read(f"labels/{label}/return")[store.offsets[:-1]]
    lengths = store.read("episodes/length")
    distractor = np.array([expert.drawn_cup(s) == "distractor" for s in levels])
    perturbed = np.array([draw_perturbation(s, expert.perturbed_fraction, expert.kinds)
                          is not None for s in levels])
    target = target_return(store, label, quantile)
    groups = {}
    for cup, lifted in (("target", ~distractor), ("distractor", distractor)):
        for kind, mask in (("clean", ~perturbed), ("perturbed", perturbed)):
            chosen = lifted & mask
            if chosen.any():
                groups[f"{cup}, {kind}"] = {
                    "episodes": int(chosen.sum()), "length": float(lengths[chosen].mean()),
                    "R_0": float(first[chosen].mean()), "R_0_std": float(first[chosen].std()),
                    "reaches_target": float((first[chosen] >= target).mean())}
    store.close()
    return {
        "store": path, "label": label, "target_return": target, "quantile": quantile,
        "groups": groups,
        "auc_target_vs_distractor": auc(first[~distractor], first[distractor]),
        "auc_clean": auc(first[~distractor & ~perturbed], first[distractor & ~perturbed]),
        "auc_perturbed": auc(first[~distractor & perturbed], first[distractor & perturbed]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stores", nargs="+")
    parser.add_argument("--label", default="arp")
    parser.add_argument("--quantile", type=float, default=0.5)
    args = parser.parse_args()
    for path in args.stores:
        print(json.dumps(return_information(path, args.label, args.quantile), indent=1))


if __name__ == "__main__":
    main()
