"""How far off is a Pick Up Cup world model's move, teacher-forced on demonstrations? (issue 23)

On Pick Up Cup only the first keypoint depends on the level (it brings the gripper over the
cup); a grasp needs it within about 2 cm along the table's depth (bench/RESULTS.md, "Why,
measured"). For each run folder given (``checkpoints/final.ckpt``, else ``last.ckpt``, of an
RSSM, ARP-RSSM or ARP-RSSM+), this runs the model over whole demonstrations of a store from
their first step, in eval mode (the posterior's mean; the deployment's latents), and reports
the RMS error of the predicted move against the one it learns to imitate (the windows'
``target_actions``: the expert's intended move where the store records one, else the executed
move), in cm (``MAX_TRANSLATION`` metres per action unit), for

- ``first``: the first move, along x (the table's depth) and y (across);
- ``within_tolerance``: the share of first moves within 2 cm along x and 3 cm along y
  (where the replayed expert still grasps; "Why, measured");
- ``clean_first`` / ``perturbed_first``: the first move on clean demonstrations and on those
  whose expert made a mistake (``pickup_cup_perturbations``, at the store's expert's
  ``perturbed_fraction``: the first move of a ``short`` or ``overshoot`` episode is the
  mistake itself, and in a store without intended actions the policy is taught to copy it);
- ``later``: every later move (the descent, the grasp, the lift and the recoveries), x / y /
  z, and the gripper's open-or-close sign agreement.

It reads the training store (``--split train``: the demonstrations it learnt from) or the
validation store (held-out levels of the training region), the ones design choices are made
on. ``--store`` reads another, e.g. the test region's demonstrations: for the report of a
finished run only (issue 23 asks by how much each change moved the test region's first-move
error), never to choose a design.

``--probe <store> --mvmae <checkpoint>`` asks instead how much of the first move a frozen
representation holds: ridge regressions (dual form, standardized inputs) from the first frame's
multi-view autoencoder tokens, flattened, and from its raw pixels to the expert's first move,
fit on the first 80% of the demonstrations and scored (RMS, cm) on the rest.

  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_first_move.py \\
      runs/experiments/pickup_cup/learn/pickup_cup_recovery/rssm/seed_* --episodes 400
  OMP_NUM_THREADS=1 .venv/bin/python bench/bench_first_move.py \\
      --probe data/experiments/pickup_cup/learn/pickup_cup_recovery/train.h5 \\
      --mvmae runs/experiments/pickup_cup/learn/pickup_cup_recovery/pretrain/checkpoints/final.ckpt
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from bench_return_sensitivity import checkpoint_of

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.models.mvmae import load_mvmae
from arp_lightning.store.reader import TrajectoryStore
from arp_lightning_plugins.envs.pickup_cup.env import MAX_TRANSLATION
from arp_lightning_plugins.experts.pickup_cup_perturbations import draw_perturbation

CM = 100.0 * MAX_TRANSLATION  # cm per action unit
TOLERANCE_CM = (2.0, 3.0)  # x, y: the replayed expert's first move still grasps


def whole_episodes(dataset: TrajectoryWindows, episodes: int) -> dict[str, torch.Tensor]:
    """The window that ends at each of the first ``episodes`` episodes' last step; every
    demonstration is shorter than the context, so each window starts at the episode's start
    (left-padded), as the rollout starts its state there."""
    store = dataset.store
    n = min(episodes, store.num_episodes)
    lengths = np.asarray(store.lengths[:n])
    if lengths.max() > dataset.context_length:
        raise SystemExit(f"{store.path}: episodes up to {lengths.max()} steps, longer than the "
                         f"model's context {dataset.context_length}")
    last = np.asarray(store.offsets[:n]) + lengths - 1
    return dataset.__getitems__(last.tolist())


def rms(errors: np.ndarray) -> list[float]:
    return [round(float(v), 2) for v in np.sqrt((errors ** 2).mean(0))] if len(errors) else []


def perturbed_fraction(store: TrajectoryStore) -> float:
    """The ``perturbed_fraction`` of the expert that collected ``store`` (0: none)."""
    expert = store.provenance.get("expert")
    return float(expert.get("perturbed_fraction", 0.0)) if isinstance(expert, dict) else 0.0


def first_move_errors(run: Path, split: str, episodes: int, store: Path | None = None) -> dict:
    checkpoint = checkpoint_of(run)
    data = torch.load(checkpoint, map_location="cpu", weights_only=False)[
        "datamodule_hyper_parameters"]
    model = ARPRSSM.load_from_checkpoint(checkpoint, map_location="cpu").eval()
    store = str(store) if store else data[split]
    dataset = TrajectoryWindows(store, data["label"], None, data["context_length"],
                                data["frame_stack"])
    batch = whole_episodes(dataset, episodes)
    with torch.no_grad():
        out = model(batch["frames"], batch["returns"], batch["actions"], batch["mask"])
    mask = batch["mask"].numpy()
    first = mask.argmax(1)  # the first real step of each left-padded window
    rows = np.arange(len(mask))
    predicted, expert = out["action"].numpy(), batch["target_actions"].numpy()
    error = (np.clip(predicted, -1, 1) - expert)[..., :3] * CM
    first_error = error[rows, first, :2]
    seeds, fraction = dataset.store.level_seeds[: len(mask)], perturbed_fraction(dataset.store)
    perturbed = np.array([draw_perturbation(int(s), fraction) is not None for s in seeds])
    later = mask.copy()
    later[rows, first] = False
    grip_agrees = np.sign(predicted[..., 3]) == np.sign(expert[..., 3])
    return {
        "run": str(run), "checkpoint": str(checkpoint), "store": store,
        "episodes": len(mask), "perturbed": int(perturbed.sum()),
        "first": rms(first_error),
        "within_tolerance": round(float(np.mean(np.all(np.abs(first_error) <= TOLERANCE_CM,
                                                        axis=1))), 3),
        "clean_first": rms(first_error[~perturbed]),
        "perturbed_first": rms(first_error[perturbed]),
        "later": rms(error[later]),
        "later_gripper_agrees": round(float(grip_agrees[later].mean()), 3),
    }


def ridge_errors(inputs: np.ndarray, moves: np.ndarray, penalty: float) -> list[float]:
    """RMS error (cm) on the last 20% of a ridge regression fit on the first 80%."""
    n = int(0.8 * len(inputs))
    mean, std = inputs[:n].mean(0), inputs[:n].std(0) + 1e-6
    x = (inputs - mean) / std
    gram = x[:n] @ x[:n].T
    alpha = np.linalg.solve(gram + penalty * np.eye(n), moves[:n] - moves[:n].mean(0))
    predicted = x[n:] @ x[:n].T @ alpha + moves[:n].mean(0)
    return rms((predicted - moves[n:]) * CM)


def probe(store_path: Path, mvmae: Path) -> dict:
    store = TrajectoryStore(store_path)
    starts = np.asarray(store.offsets[:-1])
    frames = np.stack([store.step_frame(int(i)) for i in starts])
    moves = store.read("actions")[starts][:, :2].astype(np.float64)
    mae = load_mvmae(str(mvmae)).eval()
    with torch.no_grad():
        tokens = torch.cat([mae.embed(torch.from_numpy(frames[i : i + 100]))
                            for i in range(0, len(frames), 100)]).flatten(1).numpy()
    pixels = frames.reshape(len(frames), -1) / 255.0
    return {"store": str(store_path), "mvmae": str(mvmae), "demos": len(frames),
            "first_move_std": rms((moves - moves.mean(0)) * CM),
            **{f"{name}_ridge_{penalty:g}": ridge_errors(x.astype(np.float64), moves, penalty)
               for name, x in (("mvmae_tokens", tokens), ("pixels", pixels))
               for penalty in (10.0, 100.0, 1000.0)}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path)
    parser.add_argument("--split", choices=("train", "val"), default="train")
    parser.add_argument("--store", type=Path,
                        help="read this store instead of the run's --split (a report only)")
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--probe", type=Path, help="a store to probe a frozen representation on")
    parser.add_argument("--mvmae", type=Path, help="the autoencoder checkpoint --probe reads")
    args = parser.parse_args()
    torch.manual_seed(0)
    if args.probe:
        if not args.mvmae:
            raise SystemExit("--probe needs --mvmae <checkpoint>")
        print(json.dumps(probe(args.probe, args.mvmae)), flush=True)
    for run in args.runs:
        print(json.dumps(first_move_errors(run, args.split, args.episodes, args.store)), flush=True)


if __name__ == "__main__":
    main()
