"""The experiment's jobs: each calls one ``arp`` stage in a worker process and returns what
its marker records (``outputs`` that must exist for it to stay up to date).

Module-level functions with plain arguments, so :class:`~arp_lightning.jobs.JobPool` can
run them; the runner (:mod:`arp_lightning.experiments.plan`) decides their arguments.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from arp_lightning.pipeline import file_digest

# Each stage's version: raise one when a change of the code changes what the stage makes, so
# the jobs it affects are redone (it is part of every job's settings, and so of the results
# ledger's fingerprints).
VERSIONS = {"collect": 1, "label": 1, "finetune": 1, "pretrain": 1, "fit": 1, "evaluate": 1,
            "cycle": 1, "reward_map": 1}


def collect_split(out_dir: str, env: str, expert: Any, env_kwargs: dict[str, Any], split: str,
                  settings: dict[str, Any], keep_failures: bool = False) -> dict[str, Any]:
    """One split's expert demonstrations (``arp collect``), ``<out_dir>/<split>.h5``."""
    from arp_lightning.stages.collect import Split, collect
    from arp_lightning.store import TrajectoryStore

    collect(env=env, expert=expert, out_dir=out_dir, splits={split: Split(**settings)},
            env_kwargs=env_kwargs, keep_failures=keep_failures, overwrite=True)
    path = Path(out_dir) / f"{split}.h5"
    store = TrajectoryStore(path)
    result = {"outputs": [str(path)], "instruction": store.instruction,
              "provenance": store.provenance.get("fingerprint")}
    store.close()
    return result


def label_stores(stores: list[str], name: str, encoder: dict[str, Any],
                 options: dict[str, Any], report_dir: str) -> dict[str, Any]:
    """``arp label`` on a dataset's stores; the result holds the label's fingerprint."""
    from arp_lightning.stages.label import label
    from arp_lightning.store import TrajectoryStore

    label(stores=stores, name=name, encoder=encoder, report_dir=report_dir, **options)
    store = TrajectoryStore(stores[0])
    attrs = store.label_attrs(name)
    result = {"outputs": list(stores), "label": name, "fingerprint": attrs["fingerprint"],
              "instruction": store.instruction}
    store.close()
    return result


def finetune(config: str, run_dir: str, train: str, val: str, args: list[str]) -> dict[str, Any]:
    """CLIP-Adapters trained with L_VIP + beta * L_IDM (section 3.3); keeps the checkpoint
    with the lowest validation loss."""
    from arp_lightning.lightning_cli import ArpLightningCLI

    run = Path(run_dir)
    checkpoint = {
        "class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
        "init_args": {"dirpath": str(run / "checkpoints"), "monitor": "val/loss",
                      "mode": "min", "filename": "best", "enable_version_counter": False},
    }
    cli = ArpLightningCLI([
        "fit", "--config", config,
        f"--trainer.default_root_dir={run}",
        f"--trainer.callbacks={json.dumps([checkpoint])}",
        f"--trainer.logger.init_args.save_dir={run.parent}",
        f"--trainer.logger.init_args.name={run.name}",
        "--trainer.logger.init_args.version=tensorboard",
        f"--data.init_args.train_store={train}",
        f"--data.init_args.val_store={val}",
        *args,
    ])
    return _checkpoint_result(cli.trainer.checkpoint_callback.best_model_path)


def fit(args: list[str], checkpoints: str) -> dict[str, Any]:
    """``arp fit`` with the given arguments, going on from ``<checkpoints>/last.ckpt`` where
    an unfinished attempt left one; the result names the final model, ``final.ckpt``."""
    from arp_lightning.lightning_cli import ArpLightningCLI

    folder = Path(checkpoints)
    last = folder / "last.ckpt"
    cli = ArpLightningCLI([*args, *([f"--ckpt_path={last}"] if last.is_file() else [])])
    final = folder / "final.ckpt"
    cli.trainer.save_checkpoint(final)
    return _checkpoint_result(str(final))


def _checkpoint_result(ckpt: str) -> dict[str, Any]:
    return {"ckpt": ckpt, "digest": file_digest(ckpt), "outputs": [ckpt]}


def evaluate(out: str, **kwargs: Any) -> dict[str, Any]:
    """``arp evaluate``: scores on the task's train and test envs."""
    from arp_lightning.stages.evaluate import evaluate as evaluate_stage

    evaluate_stage(out=out, **kwargs)
    return {"outputs": [out], "scores": json.loads(Path(out).read_text())}


def cycle(out: str, **kwargs: Any) -> dict[str, Any]:
    """``arp cycle``: cycle-consistency of the hidden states on the task's test env."""
    from arp_lightning.stages.evaluate import cycle as cycle_stage

    cycle_stage(out=out, **kwargs)
    return {"outputs": [out], "table": json.loads(Path(out).read_text())}


def reward_map(out_dir: str, **kwargs: Any) -> dict[str, Any]:
    """``arp reward-map`` of one label's reward on the task's envs: its figures per env and
    its plots (``images``)."""
    from arp_lightning.stages.reward_map import reward_map as reward_map_stage

    reward_map_stage(out_dir=out_dir, **kwargs)
    out = Path(out_dir)
    figures = json.loads((out / "reward_map.json").read_text())
    images = [out / f"reward_map_{env_id.replace('/', '_')}.png" for env_id in figures]
    return {"outputs": [str(out / "reward_map.json")], "figures": figures,
            "images": [str(p) for p in images if p.is_file()]}


def evaluation_summary(result: dict[str, Any]) -> str:
    """``train 0.280, test 0.280 (goal misgeneralization 0.160)``: a finished evaluation."""
    from arp_lightning.stages.report import rate_text

    scores = result["scores"]
    return (f"train {rate_text(scores.get('train/expert_normalized_score'))}, "
            f"test {rate_text(scores.get('test/expert_normalized_score'))} (goal "
            f"misgeneralization {rate_text(scores.get('test/goal_misgeneralization'))})")
