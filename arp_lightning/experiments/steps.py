"""The experiment's jobs: each calls one ``arp`` stage in a worker process and returns what
its marker records (``outputs`` that must exist for it to stay up to date).

Module-level functions with plain arguments, so :class:`~arp_lightning.jobs.JobPool` can
run them; the plan (:mod:`arp_lightning.experiments.stage_jobs`) decides their arguments. A job
takes its stage's options flat, as an experiment file writes them and its key records them
(:func:`stage_arguments` groups them as the stage takes them), and builds its result from
what the stage returns.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

from arp_lightning.fingerprint import file_digest

# Each stage's version: raise one when a change of the code changes what the stage makes, so
# the jobs it affects are redone (it is part of every job's settings, and so of the results
# ledger's fingerprints).
VERSIONS = {"collect": 1, "label": 1, "finetune": 1, "pretrain": 1, "fit": 1, "evaluate": 1,
            "cycle": 2, "reward_map": 1,
            "return_sensitivity": 1}


def stage_arguments(stage_fn: Callable[..., Any], options: dict[str, Any]) -> dict[str, Any]:
    """A stage's keyword arguments from the flat options an experiment records
    (``batch_size: 32``): the fields of each of its dataclass-typed parameters (``rollout:
    RolloutSettings``) gathered into one."""
    arguments = dict(options)
    for name, kind in _groups(stage_fn).items():
        fields = {f.name for f in dataclasses.fields(kind)}
        arguments[name] = kind(**{k: arguments.pop(k) for k in list(arguments) if k in fields})
    return arguments


def flat_options(stage_fn: Callable[..., Any]) -> list[str]:
    """The flat option names :func:`stage_arguments` takes for ``stage_fn``: its parameters,
    with the fields of a dataclass-typed one in its place."""
    groups = _groups(stage_fn)
    return [option for name in typing.get_type_hints(stage_fn) if name != "return"
            for option in ([f.name for f in dataclasses.fields(groups[name])]
                           if name in groups else [name])]


def _groups(stage_fn: Callable[..., Any]) -> dict[str, type]:
    return {name: kind for name, kind in typing.get_type_hints(stage_fn).items()
            if name != "return" and dataclasses.is_dataclass(kind)}


def collect_split(out_dir: str, env: str, expert: Any, env_kwargs: dict[str, Any], split: str,
                  settings: dict[str, Any], keep_failures: bool = False,
                  max_length: int | None = None) -> dict[str, Any]:
    """One split's expert demonstrations (``arp collect``), ``<out_dir>/<split>.h5``."""
    from arp_lightning.stages.collect import Split, collect

    store = collect(env=env, expert=expert, out_dir=out_dir, splits={split: Split(**settings)},
                    env_kwargs=env_kwargs, keep_failures=keep_failures, max_length=max_length,
                    overwrite=True)[split]
    return {"outputs": [str(store.path)], "instruction": store.instruction,
            "provenance": store.fingerprint}


def label_stores(stores: list[str], name: str, encoder: dict[str, Any],
                 options: dict[str, Any], report_dir: str) -> dict[str, Any]:
    """``arp label`` on a dataset's stores with the flat ``arp label`` options of an
    experiment's ``labels`` entry; the result holds the label's fingerprint."""
    from arp_lightning.stages.label import label

    made = label(stores=stores, name=name, encoder=encoder, report_dir=report_dir,
                 **stage_arguments(label, options))
    return {"outputs": list(stores), "label": name, "fingerprint": made.fingerprints[0],
            "instruction": made.instruction}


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
    """``arp evaluate`` with flat options: scores on the task's train and test envs."""
    from arp_lightning.stages.evaluate import evaluate as evaluate_stage

    scores = evaluate_stage(out=out, **stage_arguments(evaluate_stage, kwargs))
    return {"outputs": [out], "scores": scores}


def cycle(out: str, **kwargs: Any) -> dict[str, Any]:
    """``arp cycle`` with flat options: cycle-consistency of the hidden states on the task's
    test env."""
    from arp_lightning.stages.evaluate import cycle as cycle_stage

    table = cycle_stage(out=out, **stage_arguments(cycle_stage, kwargs))
    return {"outputs": [out], "table": table}


def return_sensitivity(out: str, **kwargs: Any) -> dict[str, Any]:
    """``arp return-sensitivity``: how far the agent's action moves with its return-to-go on
    its validation windows."""
    from arp_lightning.stages.evaluate import return_sensitivity as sensitivity_stage

    return {"outputs": [out], "sensitivity": sensitivity_stage(out=out, **kwargs)}


def reward_map(out_dir: str, **kwargs: Any) -> dict[str, Any]:
    """``arp reward-map`` of one label's reward on the task's envs: its figures per env and
    its plots (``images``)."""
    from arp_lightning.stages.reward_map import reward_map as reward_map_stage

    maps = reward_map_stage(out_dir=out_dir, **kwargs)
    return {"outputs": [str(maps.path)], "figures": maps.figures,
            "images": [str(p) for p in maps.images.values()]}


def evaluation_summary(result: dict[str, Any]) -> str:
    """``train 0.280, test 0.280 (goal misgeneralization 0.160)``: a finished evaluation."""
    from arp_lightning.stages.report import rate_text

    scores = result["scores"]
    return (f"train {rate_text(scores.get('train/expert_normalized_score'))}, "
            f"test {rate_text(scores.get('test/expert_normalized_score'))} (goal "
            f"misgeneralization {rate_text(scores.get('test/goal_misgeneralization'))})")
