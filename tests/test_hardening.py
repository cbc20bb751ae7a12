"""Hardening: killed stages resume to the same outputs; user mistakes are one line.

Fault injection: each stage runs in a forked child that a test hook pauses at a known
point after partial work (a store finished, features written, an epoch checkpointed);
the child is SIGKILLed there and the stage rerun here, which must give what an
uninterrupted run gives. The bad-input table runs one mistake per row and asserts a
single-line message naming the field or file, with nothing written.
"""

import json
import multiprocessing
import os
import re
import signal
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import yaml

from arp_lightning.cli import main, run
from arp_lightning.data import collect as collect_module
from arp_lightning.data import label as label_module
from arp_lightning.data.store import TrajectoryStore
from arp_lightning.errors import ConfigError
from arp_lightning.lightning_cli import LOGGER_VERSION_KEY
from tests.store_fixtures import write_store
from tests.tiny_store import write_tiny_store

ROOT = Path(__file__).resolve().parents[1]
ENCODER = json.dumps({"name": "mini_clip", "checkpoint": None, "batch_size": 8})
TINY_CNN = json.dumps({"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2})
PATH_ATTRS = {"train_store", "fingerprint"}  # label attributes that name the store's path


def _child(args: list[str]) -> None:
    torch.set_num_threads(1)
    main(args)


def start(args: list[str]) -> multiprocessing.Process:
    """``arp <args>`` in a forked child (it inherits this process's test hooks)."""
    child = multiprocessing.get_context("fork").Process(target=_child, args=(args,))
    child.start()
    return child


def wait_for(marker: Path, child: multiprocessing.Process) -> None:
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert child.is_alive(), f"the child ended (code {child.exitcode}) before {marker.name}"
        assert time.monotonic() < deadline, f"no {marker.name} after 120 s"
        time.sleep(0.02)


def kill_when(marker: Path, args: list[str]) -> None:
    """Run ``arp <args>`` in a child and SIGKILL it once ``marker`` exists."""
    child = start(args)
    wait_for(marker, child)
    os.kill(child.pid, signal.SIGKILL)
    child.join()
    assert child.exitcode == -signal.SIGKILL


def pause_after(monkeypatch, module, name: str, calls: int, marker: Path,
                release: Path | None = None) -> None:
    """After its ``calls``-th call, ``module.name`` touches ``marker`` and hangs until
    ``release`` exists (for ever without one)."""
    real, count = getattr(module, name), [0]

    def paused(*args, **kwargs):
        out = real(*args, **kwargs)
        count[0] += 1
        if count[0] == calls:
            marker.touch()
            while release is None or not release.exists():
                time.sleep(0.02)
        return out

    monkeypatch.setattr(module, name, paused)


def store_content(path: Path) -> dict:
    """Every dataset and attribute of a store (leaving out those that name its path)."""
    content = {}

    def visit(name, item):
        attrs = {k: v for k, v in item.attrs.items() if k not in PATH_ATTRS}
        content[name] = (item[()] if isinstance(item, h5py.Dataset) else None, attrs)

    with h5py.File(path, "r") as f:
        visit("/", f)
        f.visititems(visit)
    return content


def assert_same_store(a: Path, b: Path) -> None:
    ca, cb = store_content(a), store_content(b)
    assert ca.keys() == cb.keys()
    np.testing.assert_equal(ca, cb)


def test_killed_collect_reruns_to_the_same_stores(tmp_path, monkeypatch, capsys):
    config = tmp_path / "collect.yaml"
    config.write_text(yaml.safe_dump({
        "env": "arp/MazeI-train-v0", "expert": "maze_bfs", "env_kwargs": {"frame_size": 32},
        "splits": {"train": {"episodes": 2, "seed": 0},
                   "val": {"episodes": 3, "seed": 1, "start_level": 500, "num_levels": 500}},
    }))
    ref, data, marker = tmp_path / "reference", tmp_path / "data", tmp_path / "paused"
    main(["collect", "--config", str(config), "--out_dir", str(ref)])
    with monkeypatch.context() as m:  # train's two episodes and val's first are played
        pause_after(m, collect_module, "run_episode", 3, marker)
        kill_when(marker, ["collect", "--config", str(config), "--out_dir", str(data)])
    assert {"train.h5", "val.h5.partial"} <= {p.name for p in data.iterdir()}
    capsys.readouterr()
    main(["collect", "--config", str(config), "--out_dir", str(data)])
    assert f"{data / 'train.h5'} up to date, skipped" in capsys.readouterr().out
    assert sorted(p.name for p in data.iterdir()) == ["train.h5", "val.h5"]
    for name in ("train.h5", "val.h5"):
        assert_same_store(ref / name, data / name)


def test_killed_label_reruns_to_the_same_labels(tmp_path, monkeypatch):
    ref, data, marker = tmp_path / "reference", tmp_path / "data", tmp_path / "paused"
    for folder in (ref, data):
        write_store(folder / "train.h5", lengths=(5, 3, 7))
        write_store(folder / "val.h5", lengths=(4, 6))

    def label_args(folder: Path) -> list[str]:
        return ["label", "--stores", f"[{folder / 'train.h5'}, {folder / 'val.h5'}]",
                "--encoder", ENCODER, "--features", "mini_clip"]

    main(label_args(ref))
    with monkeypatch.context() as m:  # killed once train.h5's features are written
        pause_after(m, label_module, "write_step_group", 1, marker)
        kill_when(marker, label_args(data))
    killed = TrajectoryStore(data / "train.h5")
    assert killed.features_attrs("mini_clip") is not None and killed.labels() == {}
    killed.close()
    main(label_args(data))
    for name in ("train.h5", "val.h5"):
        assert_same_store(ref / name, data / name)
    assert not list(data.glob("*.lock"))


def _checkpointing(init_args: dict, marker: Path | None = None) -> str:
    """``--trainer.callbacks`` with a ModelCheckpoint (and a Stall at epoch 1 to kill at)."""
    callbacks = [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"save_last": True, **init_args}}]
    if marker is not None:
        callbacks.append({"class_path": "tests.tiny_lightning.Stall",
                          "init_args": {"epoch": 1, "marker": str(marker)}})
    return f"--trainer.callbacks={json.dumps(callbacks)}"


def killed_fit_resumed(args: list[str], checkpoint: dict, marker: Path):
    """Kill ``arp fit <args>`` after its first epoch, then resume it with ``--ckpt_path
    last``; returns the resumed LightningCLI."""
    kill_when(marker, [*args, _checkpointing(checkpoint, marker)])
    return run([*args, _checkpointing(checkpoint), "--ckpt_path", "last"])


def assert_continued(cli, runs: Path, epochs: int) -> None:
    """The resumed fit ran to the end in the killed run's logger version."""
    assert cli.trainer.current_epoch == epochs
    assert cli.trainer.global_step == epochs * cli.trainer.num_training_batches
    assert [p.name for p in runs.iterdir()] == ["version_0"]
    assert Path(cli.trainer.logger.log_dir) == runs / "version_0"
    assert len(list((runs / "version_0").glob("events.out.tfevents.*"))) == 2


def test_killed_policy_fit_resumes_in_the_same_run(tmp_path):
    store = str(write_tiny_store(tmp_path / "train.h5"))
    args = [
        "fit", "--config", str(ROOT / "configs/maze_i/arp_dt.yaml"), "--trainer.max_epochs=2",
        "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
        f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}",
        "--trainer.logger.init_args.name=dt", f"--data.init_args.train={store}",
        f"--data.init_args.val={store}", "--data.init_args.features=null",
        "--data.init_args.num_workers=0", "--data.init_args.batch_size=4",
        f"--model.init_args.obs_encoder={TINY_CNN}", "--model.init_args.width=16",
        "--model.init_args.heads=2",
    ]
    cli = killed_fit_resumed(args, {}, tmp_path / "paused")
    assert_continued(cli, tmp_path / "runs" / "dt", 2)
    last = torch.load(tmp_path / "runs/dt/version_0/checkpoints/last.ckpt", weights_only=True)
    assert last[LOGGER_VERSION_KEY] == 0 and last["epoch"] == 1


def test_killed_finetuning_resumes_in_the_same_run(tmp_path):
    write_store(tmp_path / "train.h5", lengths=(4, 3, 5))
    write_store(tmp_path / "val.h5", lengths=(3, 2))
    args = [
        "fit", "--config", str(ROOT / "configs/maze_i/finetune.yaml"), "--trainer.max_epochs=2",
        "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
        f"--trainer.default_root_dir={tmp_path}",
        f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}",
        f"--model.init_args.encoder={ENCODER}", "--model.init_args.instruction=collect the coin",
        "--model.init_args.adapter_hidden=16", "--model.init_args.idm_hidden=8",
        f"--data.init_args.train_store={tmp_path / 'train.h5'}",
        f"--data.init_args.val_store={tmp_path / 'val.h5'}", "--data.init_args.batch_size=4",
    ]
    checkpoint = {"dirpath": str(tmp_path / "ckpt"), "monitor": "val/loss", "filename": "best",
                  "enable_version_counter": False}
    cli = killed_fit_resumed(args, checkpoint, tmp_path / "paused")
    assert_continued(cli, tmp_path / "runs" / "finetune", 2)
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["best.ckpt", "last.ckpt"]


def test_a_second_label_or_a_fit_on_a_store_being_labelled_stops_at_once(tmp_path, monkeypatch):
    store = write_tiny_store(tmp_path / "train.h5")
    label_args = ["label", "--stores", f"[{store}]", "--name", "second", "--encoder", ENCODER]
    marker, release = tmp_path / "computing", tmp_path / "go_on"
    with monkeypatch.context() as m:  # the first label pauses after computing its rewards
        pause_after(m, label_module, "compute_rewards", 1, marker, release)
        first = start(label_args)
        wait_for(marker, first)
    monkeypatch.setattr(label_module, "compute_rewards", None)  # the second must not compute
    with pytest.raises(SystemExit) as info:
        main(label_args)
    busy = rf"^arp label: error: {re.escape(str(store))}: in use by `.+`, pid {first.pid}; wait"
    assert re.match(busy, str(info.value.code))
    with pytest.raises(SystemExit, match=r"arp fit: error: .*train\.h5: in use by `.+`, pid"):
        main(["fit", "--config", str(ROOT / "configs/maze_i/arp_dt.yaml"),
              f"--data.init_args.train={store}", f"--data.init_args.val={store}",
              "--data.init_args.features=null", f"--model.init_args.obs_encoder={TINY_CNN}",
              f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}"])
    release.touch()
    first.join(60)
    assert first.exitcode == 0
    assert "second" in TrajectoryStore(store).labels()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["computing", "go_on", "train.h5",
                                                          "train.labels"]


FIT = ["fit", "--config", str(ROOT / "configs/maze_i/arp_dt.yaml"),
       "--trainer.logger.init_args.save_dir=runs", "--trainer.callbacks=[]",
       "--data.init_args.train=data/train.h5", "--data.init_args.val=data/train.h5",
       "--data.init_args.features=null", "--data.init_args.num_workers=0",
       f"--model.init_args.obs_encoder={TINY_CNN}", "--trainer.max_epochs=1"]
LABEL = ["label", "--stores", "[data/train.h5]"]
COLLECT = ["collect", "--env", "arp/MazeI-train-v0", "--expert", "maze_bfs", "--out_dir", "out"]
MISTAKES = {  # name: (arguments, what the one-line message must say)
    "fit: misspelled option": (
        [*FIT, "--model.init_args.widht=3"],
        r"model\.init_args\.widht: unknown option of ARPDecisionTransformer; "
        r"did you mean 'width'\?"),
    "fit: misspelled key in a config": (
        [*FIT, "--config", "typo.yaml"],
        r"data\.init_args\.batch_sise: unknown option of TrajectoryDataModule; "
        r"did you mean 'batch_size'\?"),
    "fit: misspelled section": (
        [*FIT, "--trainr.max_epochs=1"],
        r"unknown option --trainr\.max_epochs; did you mean '--trainer\.max_epochs'\?"),
    "fit: wrong type": (
        [*FIT, "--trainer.max_epochs=abc"],
        r"trainer\.max_epochs: expected an integer or null, got 'abc'"),
    "fit: invalid value": ([*FIT, "--trainer.max_epochs=-5"], r"`max_epochs` must be"),
    "fit: missing config file": (
        [*FIT, "--config", "missing.yaml"], r"config: file not found: .*/missing\.yaml"),
    "fit: broken YAML": ([*FIT, "--config", "broken.yaml"], r"broken\.yaml:\d+:\d+: invalid YAML"),
    "fit: missing checkpoint": (
        [*FIT, "--ckpt_path", "missing.ckpt"], r"ckpt_path: checkpoint missing\.ckpt not found"),
    "fit: corrupt checkpoint": (
        [*FIT, "--ckpt_path", "corrupt.ckpt"],
        r"ckpt_path: corrupt\.ckpt is not a readable checkpoint \(truncated or corrupt\)"),
    "fit: nothing to resume": (
        [*FIT, "--ckpt_path", "last"], r"ckpt_path: last: no last\.ckpt in runs/tensorboard/\*"),
    "fit: missing encoder checkpoint": (
        [*FIT, "--model.init_args.obs_encoder={name: frozen_features, encoder: "
               "{name: mini_clip, checkpoint: none.pt}}"],
        r"encoder\.checkpoint: mini-CLIP checkpoint none\.pt not found"),
    "fit: unknown plugin": (
        [*FIT, "--model.init_args.obs_encoder={name: impala_cnnn}"],
        r"unknown policy 'impala_cnnn'"),
    "fit: unknown class": (
        [*FIT, "--model.class_path=arp_lightning.models.arp_dt.Nope"],
        r"model: cannot import class_path 'arp_lightning\.models\.arp_dt\.Nope'"),
    "fit: missing store": (
        [*FIT, "--data.init_args.train=data/missing.h5"], r"data/missing\.h5: store not found"),
    "fit: missing label": (
        [*FIT, "--data.init_args.label=nolabel"], r"data/train\.h5: no label 'nolabel'"),
    "validate: corrupt checkpoint": (
        ["validate", *FIT[1:], "--ckpt_path", "corrupt.ckpt"],
        r"ckpt_path: corrupt\.ckpt is not a readable checkpoint"),
    "label: missing store": (["label", "--stores", "[data/missing.h5]"],
                             r"data/missing\.h5: store not found"),
    "label: corrupt store": (["label", "--stores", "[data/corrupt.h5]"],
                             r"data/corrupt\.h5: not a readable HDF5 store"),
    "label: no stores": (["label"], r"stores: required"),
    "label: misspelled option": (
        [*LABEL, "--nmae", "x"], r"unknown option --nmae; did you mean '--name'\?"),
    "label: wrong type": ([*LABEL, "--gamma", "abc"], r"gamma: expected a number, got 'abc'"),
    "label: out of range": ([*LABEL, "--gamma", "2"], r"gamma: expected 0 < gamma <= 1, got 2"),
    "label: unknown reward": (
        [*LABEL, "--encoder", ENCODER, "--reward", "{name: cosin}"], r"unknown reward 'cosin'"),
    "label: broken YAML": ([*LABEL, "--config", "broken.yaml"], r"broken\.yaml:\d+:\d+: invalid"),
    "collect: misspelled field": (
        [*COLLECT, "--splits", "{train: {episods: 1}}"],
        r"splits: unknown field 'episods' of Split; did you mean 'episodes'\?"),
    "collect: unknown env": (
        [*COLLECT, "--env", "arp/Nope-v0", "--splits", "{train: {episodes: 1}}"],
        r"unknown env 'arp/Nope-v0'"),
    "collect: store of other settings": (
        [*COLLECT, "--out_dir", "data", "--splits", "{train: {episodes: 1}}"],
        r"data/train\.h5 exists; set overwrite: true"),
    "evaluate: missing checkpoint": (
        ["evaluate", "--ckpt", "missing.ckpt"], r"ckpt: checkpoint missing\.ckpt not found"),
    "evaluate: corrupt checkpoint": (
        ["evaluate", "--ckpt", "corrupt.ckpt"], r"ckpt: corrupt\.ckpt is not a readable"),
    "evaluate: wrong type": (
        ["evaluate", "--ckpt", "x.ckpt", "--episodes", "many"],
        r"episodes: expected an integer, got 'many'"),
    "unknown command": (["fitt"], r"unknown command 'fitt'"),
}


@pytest.fixture
def workspace(tmp_path, monkeypatch):
    """A folder with a labelled store, a corrupt store and checkpoint, a config with a
    misspelled key and a broken YAML file; the commands run from it."""
    monkeypatch.chdir(tmp_path)
    write_tiny_store(tmp_path / "data" / "train.h5")
    (tmp_path / "data" / "corrupt.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(200))
    (tmp_path / "corrupt.ckpt").write_bytes(os.urandom(2000))
    (tmp_path / "typo.yaml").write_text("data:\n  init_args:\n    batch_sise: 4\n")
    (tmp_path / "broken.yaml").write_text("trainer:\n  max_epochs: 1\n  callbacks: [\n")
    return tmp_path


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("mistake", MISTAKES, ids=list(MISTAKES))
def test_a_mistake_is_one_line_naming_it_and_writes_nothing(mistake, workspace, capsys):
    args, expected = MISTAKES[mistake]
    before = _snapshot(workspace)
    with pytest.raises(SystemExit) as info:
        main(args)
    message = str(info.value.code)
    assert "\n" not in message and message.startswith(f"arp {args[0]}: error: ")
    assert re.search(expected, message), message
    err = capsys.readouterr().err
    assert "usage:" not in err and "Traceback" not in err
    assert _snapshot(workspace) == before


def test_arp_debug_keeps_the_full_text(workspace, monkeypatch):
    monkeypatch.setenv("ARP_DEBUG", "1")
    with pytest.raises(ConfigError) as info:
        main([*FIT, "--model.init_args.widht=3"])
    assert "did you mean 'width'" in str(info.value)
    assert "Does not validate against any of the Union subtypes" in str(info.value.__cause__)
