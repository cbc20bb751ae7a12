"""What a policy fit costs to reach a training-env score: job-seconds, wall time and the score.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_fit_cost.py --name baseline \\
        --config configs/tasks/maze_i/fit.yaml --config configs/methods/arp_dt.yaml \\
        --train data/maze_i/train.h5 \\
        --val data/maze_i/val.h5 --env arp/MazeI-train-v0 --max_epochs 15
    ... --name lr2e-3 --max_epochs 5 --set model.init_args.optim.lr=0.002

One ``arp fit`` of the configs (composed in order) on the given stores (epochs or
``--max_steps``; no rollouts during training: only a ``last.ckpt`` checkpoint callback), then
``arp evaluate`` of the final model on ``--env`` (``--episodes`` levels, the paper's 500-step
limit untouched). The
fit's cost is its CPU seconds (user + system of the ``arp fit`` process and its children):
a one-thread job's job-seconds on an idle core, and far steadier than wall time on a shared
machine; both are printed. One JSON line per run is appended to ``--results``
(bench/RESULTS.md, issue 22, "Training cost").
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import torch

ARP = [str(Path(sys.executable).with_name("arp"))]


def children_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(command: list[str], log: Path) -> tuple[float, float]:
    """Run ``command`` with its output in ``log``: (wall seconds, CPU seconds)."""
    cpu, began = children_cpu_seconds(), time.perf_counter()
    with open(log, "w") as out:
        done = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT)
    if done.returncode:
        raise SystemExit(f"bench_fit_cost: {' '.join(command[1:2])} failed; see {log}")
    return time.perf_counter() - began, children_cpu_seconds() - cpu


def fit_command(args: argparse.Namespace, run: Path) -> list[str]:
    checkpoint = {"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"dirpath": str(run / "checkpoints"), "save_last": True}}
    budget = ([f"--trainer.max_steps={args.max_steps}", "--trainer.max_epochs=-1"]
              if args.max_steps else [f"--trainer.max_epochs={args.max_epochs}"])
    return [
        *ARP, "fit", *(arg for config in args.config for arg in ("--config", config)),
        f"--seed_everything={args.seed}", *budget,
        f"--trainer.callbacks={json.dumps([checkpoint])}",
        f"--trainer.logger.init_args.save_dir={run.parent}",
        f"--trainer.logger.init_args.name={run.name}",
        "--trainer.logger.init_args.version=tensorboard",
        f"--data.init_args.train={args.train}", f"--data.init_args.val={args.val}",
        "--data.init_args.num_workers=0", *[f"--{kv}" for kv in args.set],
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", required=True)
    parser.add_argument("--config", action="append", required=True)
    parser.add_argument("--train", required=True)
    parser.add_argument("--val", required=True)
    parser.add_argument("--env", required=True, help="the training env the score is taken on")
    parser.add_argument("--expert", default="maze_bfs")
    parser.add_argument("--max_epochs", type=int, default=15)
    parser.add_argument("--max_steps", type=int, default=None)
    parser.add_argument("--set", action="append", default=[],
                        help="an `arp fit` override, e.g. model.init_args.optim.lr=0.002")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out_dir", default="runs/bench_fit_cost")
    parser.add_argument("--results", default="runs/bench_fit_cost/results.jsonl")
    args = parser.parse_args()
    run = Path(args.out_dir) / args.name
    run.mkdir(parents=True, exist_ok=True)
    fitted = run / "fit.json"  # a rerun after a failed evaluation keeps the fit and its cost
    if not fitted.is_file():
        fit_wall, fit_cpu = timed(fit_command(args, run), run / "fit.log")
        fitted.write_text(json.dumps({"fit_wall_s": fit_wall, "fit_cpu_s": fit_cpu}))
    cost = json.loads(fitted.read_text())
    fit_wall, fit_cpu = cost["fit_wall_s"], cost["fit_cpu_s"]
    ckpt = run / "checkpoints" / "last.ckpt"
    scores = run / "evaluation.json"
    evaluate = [*ARP, "evaluate", f"--ckpt={ckpt}", f"--envs={json.dumps({'train': args.env})}",
                f"--episodes={args.episodes}", f"--rollout.batch_size={min(args.episodes, 50)}",
                f"--rollout.expert={args.expert}", "--videos=0", f"--out={scores}"]
    eval_wall, _ = timed(evaluate, run / "evaluate.log")
    score = json.loads(scores.read_text())["train/expert_normalized_score"]
    steps = torch.load(ckpt, map_location="cpu", weights_only=False)["global_step"]
    row = {"name": args.name, "config": args.config, "set": args.set,
           "max_epochs": None if args.max_steps else args.max_epochs,
           "max_steps": args.max_steps, "steps": steps, "fit_cpu_s": round(fit_cpu, 1),
           "fit_wall_s": round(fit_wall, 1), "eval_wall_s": round(eval_wall, 1),
           "train_score": score, "episodes": args.episodes}
    print(json.dumps(row), flush=True)
    with open(args.results, "a") as f:
        f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
