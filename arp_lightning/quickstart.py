"""``arp quickstart``: Maze I end to end at a small CPU scale, every stage cached.

collect -> label with the shipped mini-CLIP -> fine-tune CLIP-Adapters and relabel
(ARP-DT+) -> fit ARP-DT, ARP-DT+ and InstructRL-style -> evaluate each on train and test
levels -> results table and Markdown report. A stage is skipped
when a marker beside its outputs records the same fingerprint of its inputs, so a second
run only prints the table again. The settings below are those of configs/quickstart.yaml.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from arp_lightning.cli import stage
from arp_lightning.report import rate_text

DEFAULT_METHODS = {"ARP-DT": "configs/maze_i/arp_dt.yaml",
                   "ARP-DT+": "configs/maze_i/arp_dt_plus.yaml",
                   "InstructRL": "configs/maze_i/instructrl.yaml"}
DEFAULT_FINETUNE = "configs/maze_i/finetune.yaml"
PLUS_LABEL = "arp_plus"
DEFAULT_SPLITS = {
    "train": {"episodes": 300, "seed": 0},
    "val": {"episodes": 20, "seed": 1, "start_level": 500, "num_levels": 500},
    "test": {"env": "arp/MazeI-test-v0", "episodes": 20, "seed": 2},
}


def fingerprint(*parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def up_to_date(marker: Path, key: str) -> dict[str, Any] | None:
    """The result ``marker`` records if its key is ``key`` and every output it lists exists."""
    if not marker.is_file():
        return None
    saved = json.loads(marker.read_text())
    outputs = [Path(p) for p in saved.get("outputs", [])]
    if saved.get("key") == key and all(p.exists() for p in outputs):
        return saved["result"]
    return None


def write_marker(marker: Path, key: str, result: dict[str, Any]) -> None:
    marker.parent.mkdir(parents=True, exist_ok=True)
    partial = marker.with_name(marker.name + ".partial")
    partial.write_text(json.dumps({"key": key, "outputs": result.get("outputs", []),
                                   "result": result}, indent=2, default=str))
    partial.replace(marker)


def cached(marker: Path, key: str, run: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``run()`` unless ``marker`` records ``key`` and every output it lists still exists."""
    saved = up_to_date(marker, key)
    if saved is not None:
        print(f"arp quickstart: {marker.parent.name}/{marker.stem}: up to date, skipped")
        return saved
    result = run()
    write_marker(marker, key, result)
    return result


def _collect(data_dir: Path, env: str, splits: dict[str, Any]) -> dict[str, Any]:
    from arp_lightning.data.collect import Split, collect

    collect(env=env, expert="maze_bfs", out_dir=str(data_dir),
            splits={k: Split(**v) for k, v in splits.items()},
            env_kwargs={"frame_size": 64}, overwrite=True)
    return {"outputs": [str(data_dir / f"{k}.h5") for k in splits]}


def _fit(method_config: str, run_dir: Path, name: str, seed: int, data_dir: Path,
         max_epochs: int, num_workers: int, mini_clip: str | None) -> dict[str, Any]:
    from arp_lightning.cli import ArpLightningCLI

    model_args = yaml.safe_load(Path(method_config).read_text())["model"]["init_args"]
    args = [
        "fit", "--config", method_config,
        f"--seed_everything={seed}",
        f"--trainer.max_epochs={max_epochs}",
        "--trainer.callbacks=[]",
        f"--trainer.logger.init_args.save_dir={run_dir.parent.parent}",
        f"--trainer.logger.init_args.name={name}",
        f"--trainer.logger.init_args.version={run_dir.name}",
        f"--data.init_args.train={data_dir / 'train.h5'}",
        f"--data.init_args.val={data_dir / 'val.h5'}",
        f"--data.init_args.num_workers={num_workers}",
    ]
    for key in ("obs_encoder", "text_encoder"):
        if key in model_args:
            spec = _with_mini_clip(model_args[key], mini_clip)
            args.append(f"--model.init_args.{key}={json.dumps(spec)}")
    cli = ArpLightningCLI.run(args)
    ckpt = cli.trainer.checkpoint_callback.best_model_path
    return {"ckpt": ckpt, "outputs": [ckpt]}


def _finetune(config: str, run_dir: Path, data_dir: Path, epochs: int,
              mini_clip: str | None) -> dict[str, Any]:
    """ARP-DT+'s encoder: CLIP-Adapters trained with L_VIP + beta * L_IDM (section 3.3)."""
    from arp_lightning.cli import ArpLightningCLI

    checkpoint = {
        "class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
        "init_args": {"dirpath": str(run_dir / "checkpoints"), "monitor": "val/loss",
                      "mode": "min", "filename": "best", "enable_version_counter": False},
    }
    spec = _with_mini_clip({"name": "mini_clip"}, mini_clip)
    encoder = [] if mini_clip is None else [f"--model.init_args.encoder={json.dumps(spec)}"]
    cli = ArpLightningCLI.run([
        "fit", "--config", config,
        f"--trainer.max_epochs={epochs}",
        f"--trainer.default_root_dir={run_dir}",
        f"--trainer.callbacks={json.dumps([checkpoint])}",
        f"--trainer.logger.init_args.save_dir={run_dir.parent}",
        f"--trainer.logger.init_args.name={run_dir.name}",
        "--trainer.logger.init_args.version=tensorboard",
        *encoder,
        f"--data.init_args.train_store={data_dir / 'train.h5'}",
        f"--data.init_args.val_store={data_dir / 'val.h5'}",
    ])
    ckpt = cli.trainer.checkpoint_callback.best_model_path
    return {"ckpt": ckpt, "outputs": [ckpt]}


def _method_label(config: str) -> str:
    return yaml.safe_load(Path(config).read_text())["data"]["init_args"].get("label") or "arp"


def _evaluate(ckpt: str, result: Path, episodes: int, batch_size: int,
              seed: int) -> dict[str, Any]:
    from arp_lightning.evaluation.stages import evaluate

    evaluate(ckpt=ckpt, episodes=episodes, batch_size=batch_size, seed=seed, out=str(result))
    return {"outputs": [str(result)], "scores": json.loads(result.read_text())}


@dataclass(frozen=True)
class MethodRun:
    """One method trained with one seed: ``<out>/<slug>/seed_<seed>``."""

    name: str
    config: str
    seed: int
    dir: Path
    fit_key: str


def _fit_and_evaluate(runs: list[MethodRun], jobs: int, torch_threads: int,
                      fit_args: tuple, eval_args: tuple) -> None:
    """Fit every run, then evaluate it, ``jobs`` at a time; each job logs to its run folder.

    A job whose marker is up to date is skipped; a finished job writes its marker at once.
    After a failure no job starts, the running ones finish and keep their markers, and the
    failures are raised together, so the next quickstart resumes with the unfinished jobs.
    """
    from arp_lightning.jobs import JobPool

    failures: list[str] = []
    with JobPool(jobs, torch_threads) as pool:
        pending: dict[Future, tuple[MethodRun, str, str]] = {}

        def start(run: MethodRun, what: str) -> None:
            marker = run.dir / f"quickstart_{what}.json"
            if what == "fit":
                key, fn, args = run.fit_key, _fit, (run.config, run.dir, run.dir.parent.name,
                                                    run.seed, *fit_args)
            else:
                ckpt = json.loads((run.dir / "quickstart_fit.json").read_text())["result"]["ckpt"]
                key = fingerprint(run.fit_key, eval_args, file_digest(ckpt))
                fn, args = _evaluate, (ckpt, run.dir / "evaluation.json", *eval_args, run.seed)
            saved = up_to_date(marker, key)
            if saved is not None:
                print(f"arp quickstart:   {what} {run.name} seed {run.seed}: up to date, skipped")
                if what == "fit":
                    start(run, "evaluate")
                return
            if what == "fit" and run.dir.exists():
                shutil.rmtree(run.dir)  # an unfinished or outdated run: start it afresh
            future = pool.submit(run.dir / f"{what}.log", fn, *args)
            pending[future] = (run, what, key)

        for run in runs:
            start(run, "fit")
        try:
            _collect_jobs(pending, failures, start)
        except KeyboardInterrupt:
            raise SystemExit("arp quickstart: interrupted; finished jobs are kept, run it again "
                             "to resume") from None
    if failures:
        raise RuntimeError("arp quickstart: " + "; ".join(failures))


def _collect_jobs(pending: dict[Future, tuple[MethodRun, str, str]], failures: list[str],
                  start: Callable[[MethodRun, str], None]) -> None:
    """Record each job as it ends: its marker and line, or its failure; then what follows."""
    while pending:
        for future in wait(pending, return_when=FIRST_COMPLETED).done:
            run, what, key = pending.pop(future)
            if future.cancelled():
                continue
            job, log = f"{what} {run.name} seed {run.seed}", run.dir / f"{what}.log"
            try:
                result, seconds = future.result()
            except BaseException as exc:  # the worker's, e.g. SystemExit from a bad config
                first_line = (str(exc).strip().splitlines() or [""])[0]
                failures.append(f"{job} failed with {type(exc).__name__}: {first_line} "
                                f"(all of it in {log})")
                for queued in pending:
                    queued.cancel()
                continue
            write_marker(run.dir / f"quickstart_{what}.json", key, result)
            scores = result.get("scores")
            summary = "" if scores is None else (
                f": train {scores['train/expert_normalized_score']:.3f}, "
                f"test {scores['test/expert_normalized_score']:.3f} (goal misgeneralization "
                f"{rate_text(scores.get('test/goal_misgeneralization'))})")
            print(f"arp quickstart:   {job} done in {seconds:.0f} s{summary} (log: {log})")
            if what == "fit" and not failures:
                start(run, "evaluate")


def _slug(method: str) -> str:
    return method.lower().replace("-", "_").replace("+", "_plus")


def _with_mini_clip(spec: dict[str, Any], checkpoint: str | None) -> dict[str, Any]:
    """An encoder spec (or a policy spec holding one) pointed at the given mini-CLIP weights
    (None: as the config has it, the shipped weights by default)."""
    if checkpoint is None:
        return spec
    if spec.get("name") == "mini_clip":
        return {**spec, "checkpoint": str(checkpoint)}
    if isinstance(spec.get("encoder"), dict):
        return {**spec, "encoder": _with_mini_clip(spec["encoder"], checkpoint)}
    return spec


@stage("quickstart")
def quickstart(
    out_dir: str = "runs/quickstart",
    data_dir: str = "data/quickstart",
    env: str = "arp/MazeI-train-v0",
    splits: dict[str, dict[str, Any]] | None = None,
    mini_clip_checkpoint: str | None = None,
    methods: dict[str, str] | None = None,
    finetune: str | None = DEFAULT_FINETUNE,
    finetune_epochs: int = 3,
    seeds: list[int] | None = None,
    max_epochs: int = 15,
    num_workers: int = 0,
    eval_episodes: int = 50,
    eval_batch_size: int = 50,
    jobs: int = 2,
    torch_threads: int = 1,
) -> None:
    """Maze I end to end on CPU: collect, label, fine-tune, train ARP-DT(+) and InstructRL, report.

    Args:
        out_dir: TensorBoard runs, evaluations and ``report.md`` go here.
        data_dir: the trajectory stores (train, val, test).
        env: the training env.
        splits: episodes per split (default: 300 train, 20 val, 20 test demonstrations).
        mini_clip_checkpoint: other mini-CLIP weights for every stage; null: the shipped ones.
        methods: method name -> its ``arp fit`` config (default: ARP-DT, ARP-DT+ and
            InstructRL); a method whose config trains on the ``arp_plus`` label needs
            ``finetune``.
        finetune: the ``arp fit`` config of the ARP-DT+ encoder fine-tuning; its adapters
            relabel the stores as ``arp_plus``. Null skips the stage.
        finetune_epochs: fine-tuning epochs (the paper: 20 at full scale).
        seeds: training and evaluation seeds (default: [0, 1]).
        max_epochs: training epochs per method (the paper: 50 at full scale).
        num_workers: DataLoader workers; on 2 cores, loading in the training process is
            fastest (workers compete with training for the cores).
        eval_episodes: levels per env in the evaluation (the paper: 100).
        eval_batch_size: envs stepped together in the evaluation.
        jobs: fit and evaluate runs going on at once, each in its own process (logs in
            its run folder); on 2 cores, 2 runs of one thread each use both.
        torch_threads: intra-op threads per fit or evaluate job. These models are small: one
            thread per job beats two. The stages before them run alone and use
            ``jobs * torch_threads`` threads.
    """
    import torch

    from arp_lightning.data.label import label
    from arp_lightning.data.store import TrajectoryStore
    from arp_lightning.encoder import build_encoder
    from arp_lightning.report import report

    for field, value in (("jobs", jobs), ("torch_threads", torch_threads)):
        if value < 1:
            raise ValueError(f"{field} must be at least 1, got {value}")
    torch.set_num_threads(jobs * torch_threads)
    started = time.time()
    out, data = Path(out_dir), Path(data_dir)
    splits = splits or DEFAULT_SPLITS
    methods = methods or DEFAULT_METHODS
    seeds = seeds if seeds is not None else [0, 1]
    for name, config in methods.items():
        if not Path(config).is_file():
            raise FileNotFoundError(f"methods.{name}: config {config} not found")
    made = {"arp", PLUS_LABEL} if finetune else {"arp"}
    method_labels = {name: _method_label(config) for name, config in methods.items()}
    for name, wanted in method_labels.items():
        if wanted not in made:
            raise ValueError(f"methods.{name}: {methods[name]} trains on label '{wanted}', which "
                             f"the quickstart does not make (it makes {sorted(made)}; "
                             f"'{PLUS_LABEL}' needs finetune)")

    total = 5 if finetune else 4  # collect, label, [fine-tune], runs, results
    steps = iter(range(1, total + 1))

    def announce(what: str) -> None:
        print(f"arp quickstart [{next(steps)}/{total}] {what}")

    announce("collect expert demonstrations")
    cached(data / ".quickstart_collect.json", fingerprint(env, splits),
           lambda: _collect(data, env, splits))
    mini_clip = mini_clip_checkpoint
    encoder = _with_mini_clip({"name": "mini_clip"}, mini_clip)
    encoder_fingerprint = build_encoder(encoder).fingerprint
    announce("label rewards and returns (and cache policy features)")
    stores = [str(data / f"{k}.h5") for k in splits]
    label(stores=stores, name="arp", encoder=encoder, features="mini_clip",
          report_dir=str(out / "label"))
    if finetune:
        announce("fine-tune CLIP-Adapters with VIP + IDM and relabel (ARP-DT+)")
        run = out / "finetune"
        key = fingerprint(file_digest(finetune), TrajectoryStore(stores[0]).label_attrs("arp")[
            "fingerprint"], finetune_epochs, encoder_fingerprint)
        adapters = cached(run / "quickstart_finetune.json", key,
                          lambda: _finetune(finetune, run, data, finetune_epochs, mini_clip))
        label(stores=stores, name=PLUS_LABEL,
              encoder={"name": "adapter", "checkpoint": adapters["ckpt"]},
              report_dir=str(out / "label_plus"))
    labels = TrajectoryStore(stores[0]).labels()
    runs = [
        MethodRun(name, config, seed, out / _slug(name) / f"seed_{seed}",
                  fingerprint(file_digest(config), labels[method_labels[name]]["fingerprint"],
                              seed, max_epochs, num_workers, encoder_fingerprint))
        for name, config in methods.items() for seed in seeds
    ]
    announce(f"fit and evaluate {', '.join(methods)} (seeds {', '.join(map(str, seeds))}; "
             f"{jobs} at a time)")
    _fit_and_evaluate(runs, jobs, torch_threads,
                      fit_args=(data, max_epochs, num_workers, mini_clip),
                      eval_args=(eval_episodes, eval_batch_size))
    announce("results")
    evaluations: dict[str, list[str]] = {}
    for run in runs:
        evaluations.setdefault(run.name, []).append(str(run.dir / "evaluation.json"))
    report(evaluations, out=str(out / "report.md"))
    print(f"arp quickstart: done in {time.time() - started:.0f} s; report {out / 'report.md'}, "
          f"TensorBoard: tensorboard --logdir {out}")
