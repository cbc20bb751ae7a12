"""Hardening: killed stages resume to the same outputs; user mistakes are one line.

Fault injection: each stage runs in a forked child that a test hook pauses at a known
point after partial work (a store finished, features written, an epoch checkpointed);
the child is SIGKILLed there and the stage rerun here, which must give what an
uninterrupted run gives. The bad-input table runs one mistake per row and asserts a
single-line message naming the field or file, with nothing written.
"""

import hashlib
import json
import multiprocessing
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import yaml

from arp_lightning import atomic as atomic_module
from arp_lightning.cli import main, run
from arp_lightning.errors import ConfigError
from arp_lightning.lightning_cli import LOGGER_VERSION_KEY
from arp_lightning.reward import RewardModel
from arp_lightning.stages import collect as collect_module
from arp_lightning.stages import label as label_module
from arp_lightning.store import TrajectoryStore, side_file, write_step_group
from arp_lightning.store import sidefiles as sidefiles_module
from tests.store_fixtures import write_store
from tests.tiny_store import write_tiny_store

ROOT = Path(__file__).resolve().parents[1]
ENCODER = json.dumps({"name": "mini_clip", "checkpoint": None, "batch_size": 8})
TINY_CNN = json.dumps({"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2})
PATH_ATTRS = {"train_store", "fingerprint"}  # label attributes that name the store's path
KILL_TRIALS = int(os.environ.get("ARP_KILL_TRIALS", "4"))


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
    """Every dataset and attribute of an HDF5 file (leaving out those that name its path)."""
    content = {}

    def visit(name, item):
        attrs = {k: v for k, v in item.attrs.items() if k not in PATH_ATTRS}
        content[name] = (item[()] if isinstance(item, h5py.Dataset) else None, attrs)

    with h5py.File(path, "r") as f:
        visit("/", f)
        f.visititems(visit)
    return content


def assert_same_files(a: Path, b: Path) -> None:
    """The two folders hold the same HDF5 files (stores and side files) with equal content."""
    files = sorted(str(p.relative_to(a)) for p in a.rglob("*.h5"))
    assert files == sorted(str(p.relative_to(b)) for p in b.rglob("*.h5"))
    for name in files:
        ca, cb = store_content(a / name), store_content(b / name)
        assert ca.keys() == cb.keys(), name
        np.testing.assert_equal(ca, cb)


def file_digests(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder``, by relative path."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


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
    assert_same_files(ref, data)


def label_args(folder: Path, *extra: str) -> list[str]:
    return ["label", "--stores", f"[{folder / 'train.h5'}, {folder / 'val.h5'}]",
            "--encoder", ENCODER, "--caches.features", "mini_clip", *extra]


def write_two_stores(folder: Path) -> None:
    write_store(folder / "train.h5", lengths=(5, 3, 7))
    write_store(folder / "val.h5", lengths=(4, 6))


def test_killed_label_reruns_to_the_same_labels(tmp_path, monkeypatch):
    ref, data, marker = tmp_path / "reference", tmp_path / "data", tmp_path / "paused"
    for folder in (ref, data):
        write_two_stores(folder)
    main(label_args(ref))
    with monkeypatch.context() as m:  # killed once train.h5's features are written
        pause_after(m, label_module, "write_step_group", 1, marker)
        kill_when(marker, label_args(data))
    killed = TrajectoryStore(data / "train.h5")
    assert killed.features_attrs("mini_clip") is not None and killed.labels() == {}
    killed.close()
    main(label_args(data))
    assert_same_files(ref, data)
    assert not list(data.glob("*.lock"))


class KillPlan:
    """Where a killed ``arp label`` dies: before the ``index``-th encoder pass (``compute``),
    after ``byte`` bytes of the ``index``-th side file (``bytes``), between that file's last
    byte and its rename (``rename``) or just after the rename (``renamed``)."""

    KINDS = ("compute", "bytes", "rename", "renamed")

    def __init__(self, kind: str, index: int, byte: int = 0) -> None:
        self.kind, self.index, self.byte = kind, index, byte

    def __repr__(self) -> str:
        return f"{self.kind} #{self.index}" + f" at byte {self.byte}" * (self.kind == "bytes")

    def install(self) -> None:
        """Patch this (child) process so that it SIGKILLs itself at the planned point."""
        count = {kind: 0 for kind in self.KINDS}

        def due(kind: str) -> bool:
            count[kind] += 1
            return kind == self.kind and count[kind] == self.index

        def die() -> None:
            os.kill(os.getpid(), signal.SIGKILL)

        real_embed, real_write, real_publish = (RewardModel.embed_with_bases,
                                                sidefiles_module.write_bytes,
                                                atomic_module.publish)

        def embed(model, *args, **kwargs):
            if due("compute"):
                die()
            return real_embed(model, *args, **kwargs)

        def write_bytes(path, data):
            if due("bytes"):
                real_write(path, data[: self.byte])
                die()
            real_write(path, data)

        def publish(partial, final):
            side = final.suffix == ".h5"  # side files only, not the stage's JSON files
            if side and due("rename"):
                die()
            real_publish(partial, final)
            if side and due("renamed"):
                die()

        RewardModel.embed_with_bases = embed
        sidefiles_module.write_bytes = write_bytes
        atomic_module.publish = publish


def _killed_label(args: list[str], plan: KillPlan) -> None:
    plan.install()
    _child(args)


def kill_plans(trials: int, passes: int, sizes: list[int], seed: int = 0) -> list[KillPlan]:
    """``trials`` kill points drawn evenly over the four kinds, at random indices (encoder
    passes, side files in the order written) and bytes."""
    rng = np.random.default_rng(seed)
    plans = []
    for trial in range(trials):
        kind = KillPlan.KINDS[trial % len(KillPlan.KINDS)]
        if kind == "compute":
            plans.append(KillPlan(kind, int(rng.integers(1, passes + 1))))
            continue
        index = int(rng.integers(1, len(sizes) + 1))
        plans.append(KillPlan(kind, index, int(rng.integers(0, sizes[index - 1]))))
    return plans


@pytest.mark.slow
def test_a_kill_anywhere_in_label_leaves_every_finished_file_and_the_rerun_finishes(
        tmp_path, monkeypatch, capsys):
    """KILL_TRIALS kills (ARP_KILL_TRIALS; bench/RESULTS.md has 50) at drawn points of ``arp
    label``: the stores and every finished side file read back bit-identical to those of an
    uninterrupted run, and the rerun gives that run's files, byte for byte."""
    work = tmp_path / "data"
    write_two_stores(work)
    args = label_args(work, "--caches.patch_tokens", "patches")
    pristine = file_digests(work)
    sizes, passes = [], []
    with monkeypatch.context() as m:  # the uninterrupted run: its side files and passes
        real_write, real_embed = sidefiles_module.write_bytes, RewardModel.embed_with_bases
        m.setattr(sidefiles_module, "write_bytes", lambda path, data: sizes.append(
            len(data)) or real_write(path, data))
        m.setattr(RewardModel, "embed_with_bases", lambda *a, **kw: passes.append(1) or
                  real_embed(*a, **kw))
        main(args)
    reference = file_digests(work)
    assert len(sizes) == 6 and len(reference) == len(pristine) + 6
    landed = {}
    for plan in kill_plans(KILL_TRIALS, len(passes), sizes):
        for folder in work.iterdir():
            if folder.is_dir():
                shutil.rmtree(folder)
        assert file_digests(work) == pristine
        child = multiprocessing.get_context("fork").Process(target=_killed_label,
                                                            args=(args, plan))
        child.start()
        child.join()
        assert child.exitcode == -signal.SIGKILL, plan
        after = {k: v for k, v in file_digests(work).items()
                 if not k.endswith((".partial", ".lock"))}  # a killed writer leaves these
        assert after == {k: reference[k] for k in after}, plan  # finished files as they were
        main(args)
        assert file_digests(work) == reference, plan
        landed[plan.kind] = landed.get(plan.kind, 0) + 1
    with capsys.disabled():
        print(f"\n{KILL_TRIALS} of {KILL_TRIALS} killed labels left every finished file "
              f"bit-identical and reran to the reference files; kills by point: {landed}")


SMALL_DISK = """
import hashlib, json, shutil, sys
from pathlib import Path
import numpy as np
from gymnasium import spaces
from arp_lightning.cli import main
from arp_lightning import atomic
from arp_lightning.store import StoreError, StoreWriter
from tests.store_fixtures import write_store

disk, big, out = Path(sys.argv[1]), Path(sys.argv[2]), {}
digests = lambda folder=disk: {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes())
                               .hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}

def stage(args):
    try:
        main(args)
    except SystemExit as exc:
        return str(exc.code)

write_store(big / "done.h5", lengths=(5, 3, 7))  # a finished store, made where it fits
shutil.copy(big / "done.h5", disk / "train.h5")
label = ["label", "--stores", f"[{disk / 'train.h5'}]", "--encoder", sys.argv[3]]
assert stage(label) is None
before = digests()  # the store and its labels
out["precheck"] = stage([*label, "--caches.features", "f", "--caches.patch_tokens", "patches"])
out["kept"] = {k: v == before.get(k) for k, v in digests().items()}
atomic.check_space = lambda path, needed: None  # now the write itself fills the disk
out["midwrite"] = stage([*label, "--caches.patch_tokens", "patches"])
out["kept_midwrite"] = {k: v == before.get(k) for k, v in digests().items()}
out["files"] = sorted(digests())
finished = digests(big)
try:
    with StoreWriter(big / "noise.h5", env_id="e", instruction="i",
                     action_space=spaces.Discrete(3), frame_shape=(64, 64, 3)) as writer:
        for level in range(100):  # 1 MiB that does not compress per episode
            noise = np.random.default_rng(level).integers(0, 256, (86, 64, 64, 3), np.uint8)
            writer.add_episode(noise, np.zeros(85), np.zeros(85), True, False, True, level)
except StoreError as exc:
    out["collect"] = str(exc)
out["store_kept"] = digests(big) == finished
print(json.dumps(out))
"""


@pytest.mark.slow
def test_a_full_disk_stops_with_one_line_and_leaves_every_finished_file(tmp_path):
    """On a 400 KiB tmpfs (a private mount namespace made by the test): the store and its
    labels fit, the patch tokens do not: ``arp label`` stops before writing, naming the side
    file and the bytes needed; with the check skipped the disk fills during the write, with
    the same line. On an 8 MiB one, the store writer (``arp collect``) stops likewise before
    the episode that does not fit. Nothing finished changes, nothing partial stays."""
    disk, big = tmp_path / "disk", tmp_path / "big"
    disk.mkdir()
    big.mkdir()
    mount = (f"mount -t tmpfs -o size=400k arp {disk} && mount -t tmpfs -o size=8m arp {big} "
             f"&& exec {sys.executable} -c {shlex.quote(SMALL_DISK)} {disk} {big} "
             f"{shlex.quote(ENCODER)}")
    if shutil.which("unshare") is None:
        pytest.skip("no unshare to mount a small tmpfs with")
    proc = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "sh", "-c", mount],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0 and proc.stderr.startswith(("unshare:", "mount:")):
        pytest.skip(f"cannot mount a small tmpfs here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.splitlines()[-1])
    patches = disk / "train.features" / "patches.h5"
    needed = r"not enough disk space: \d+ bytes needed, \d+ free; free some space, then rerun"
    assert re.fullmatch(rf"arp label: error: {re.escape(str(patches))}: {needed}",
                        out["precheck"]), out["precheck"]
    assert re.fullmatch(rf"arp label: error: {re.escape(str(patches))}: {needed}",
                        out["midwrite"]), out["midwrite"]
    assert re.fullmatch(rf"{re.escape(str(big / 'noise.h5'))}: {needed}", out["collect"])
    assert out["store_kept"]  # the finished store as it was, no noise.h5.partial
    finished = {"train.h5": True, "train.labels/arp.h5": True}
    assert out["kept_midwrite"] == {**finished, "train.features/f.h5": False}
    assert out["kept"] == {**finished, "train.features/f.h5": False}  # this run's, finished
    assert out["files"] == ["train.features/f.h5", "train.h5", "train.labels/arp.h5"]


def _checkpointing(init_args: dict, marker: Path | None = None) -> str:
    """``--trainer.callbacks`` with a ModelCheckpoint (and a Stall at epoch 1 to kill at)."""
    callbacks = [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"save_last": True, **init_args}}]
    if marker is not None:
        callbacks.append({"class_path": "tests.tiny_lightning.Stall",
                          "init_args": {"epoch": 1, "marker": str(marker)}})
    return f"--trainer.callbacks={json.dumps(callbacks)}"


def killed_fit_resumed(args: list[str], checkpoint: dict, marker: Path, resume=lambda: "last"):
    """Kill ``arp fit <args>`` after its first epoch, then resume it with ``--ckpt_path
    <resume()>`` (``last``, or the file, as ``arp experiment`` gives it); returns the resumed
    LightningCLI."""
    kill_when(marker, [*args, _checkpointing(checkpoint, marker)])
    return run([*args, _checkpointing(checkpoint), "--ckpt_path", str(resume())])


def assert_continued(cli, runs: Path, epochs: int) -> None:
    """The resumed fit ran to the end in the killed run's logger version."""
    assert cli.trainer.current_epoch == epochs
    assert cli.trainer.global_step == epochs * cli.trainer.num_training_batches
    assert [p.name for p in runs.iterdir()] == ["version_0"]
    assert Path(cli.trainer.logger.log_dir) == runs / "version_0"
    assert len(list((runs / "version_0").glob("events.out.tfevents.*"))) == 2


@pytest.mark.parametrize("given", ["last", "the file"])
def test_killed_policy_fit_resumes_in_the_same_run(tmp_path, given):
    """From ``last`` or from the checkpoint file itself, whose settings Lightning reads back
    (with the action space's values the links gave, which ARP-DT does not all take)."""
    store = str(write_tiny_store(tmp_path / "train.h5"))
    args = [
        "fit", "--config", str(ROOT / "configs/tasks/maze_i/fit.yaml"),
        "--config", str(ROOT / "configs/methods/arp_dt.yaml"), "--trainer.max_epochs=2",
        "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
        f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}",
        "--trainer.logger.init_args.name=dt", f"--data.init_args.train={store}",
        f"--data.init_args.val={store}", "--data.init_args.features=null",
        "--data.init_args.num_workers=0", "--data.init_args.batch_size=4",
        f"--model.init_args.obs_encoder={TINY_CNN}", "--model.init_args.transformer.width=16",
        "--model.init_args.transformer.heads=2",
    ]
    path = tmp_path / "runs/dt/version_0/checkpoints/last.ckpt"
    cli = killed_fit_resumed(args, {}, tmp_path / "paused",
                             lambda: "last" if given == "last" else path)
    assert_continued(cli, tmp_path / "runs" / "dt", 2)
    last = torch.load(path, weights_only=True)
    assert last[LOGGER_VERSION_KEY] == 0 and last["epoch"] == 1


def test_killed_finetuning_resumes_in_the_same_run(tmp_path):
    write_store(tmp_path / "train.h5", lengths=(4, 3, 5))
    write_store(tmp_path / "val.h5", lengths=(3, 2))
    args = [
        "fit", "--config", str(ROOT / "configs/tasks/maze_i/finetune.yaml"),
        "--trainer.max_epochs=2",
        "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
        f"--trainer.default_root_dir={tmp_path}",
        f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}",
        f"--model.init_args.encoder={ENCODER}", "--model.init_args.instruction=collect the coin",
        "--model.init_args.adapter.hidden=16", "--model.init_args.idm_hidden=8",
        "--model.init_args.adapter.centred_widths=[]",  # random weights: no locating head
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
        main(["fit", "--config", str(ROOT / "configs/tasks/maze_i/fit.yaml"),
              "--config", str(ROOT / "configs/methods/arp_dt.yaml"),
              f"--data.init_args.train={store}", f"--data.init_args.val={store}",
              "--data.init_args.features=null", f"--model.init_args.obs_encoder={TINY_CNN}",
              f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}"])
    release.touch()
    first.join(60)
    assert first.exitcode == 0
    assert "second" in TrajectoryStore(store).labels()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["computing", "go_on", "train.h5",
                                                          "train.labels"]


FIT = ["fit", "--config", str(ROOT / "configs/tasks/maze_i/fit.yaml"),
       "--config", str(ROOT / "configs/methods/arp_dt.yaml"),
       "--trainer.logger.init_args.save_dir=runs", "--trainer.callbacks=[]",
       "--data.init_args.train=data/train.h5", "--data.init_args.val=data/train.h5",
       "--data.init_args.features=null", "--data.init_args.num_workers=0",
       f"--model.init_args.obs_encoder={TINY_CNN}", "--trainer.max_epochs=1"]
LABEL = ["label", "--stores", "[data/train.h5]"]
COLLECT = ["collect", "--env", "arp/MazeI-train-v0", "--expert", "maze_bfs", "--out_dir", "out"]
PICKUP = ["collect", "--env", "arp/PickUpCup-train-v0", "--expert", "pickup_cup_script",
          "--out_dir", "out", "--splits", "{train: {episodes: 1}}"]
REWARD_MAP = ["reward-map", "--levels", "1", "--out_dir", "maps"]
VARIANTS = {  # Pick Up Cup variant files with one mistake each
    "teal.yaml": "target: {colours: [teal], region: [0, 1]}",
    "reversed.yaml": "target: {colours: [red], region: [0.6, 0.4]}",
    "shared.yaml": "target: {colours: [red], region: [0, 0.8]}\n"
                   "distractor: {colours: [red, blue], region: [0, 1]}",
}
MISTAKES = {  # name: (arguments, what the one-line message must say)
    "fit: misspelled option": (
        [*FIT, "--model.init_args.widht=3"],
        r"model\.init_args\.widht: unknown option of ARPDecisionTransformer; "
        r"did you mean 'transformer\.width'\?"),
    "fit: misspelled field of a group": (
        [*FIT, "--model.init_args.transformer.heds=3"],
        r"model\.init_args\.transformer\.heds: unknown option of ARPDecisionTransformer; "
        r"did you mean 'transformer\.heads'\?"),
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
    "label: wrong type": (
        [*LABEL, "--returns.gamma", "abc"], r"returns\.gamma: expected a number, got 'abc'"),
    "label: out of range": (
        [*LABEL, "--returns.gamma", "2"], r"returns\.gamma: expected 0 < gamma <= 1, got 2"),
    "label: option of a group given flat": (
        [*LABEL, "--gamma", "0.5"], r"unknown option --gamma; did you mean '--returns\.gamma'\?"),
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
    "fit: label side file of another store": (
        [*FIT, "--data.init_args.label=stale"],
        r"data/train\.labels/stale\.h5: made for another store \(other\.h5 of fingerprint "
        r"\w+; train\.h5 has \w+\); rerun `arp label` to replace it"),
    "fit: features side file of another store": (
        [*FIT, "--data.init_args.features=stale"],
        r"data/train\.features/stale\.h5: made for another store"),
    "fit: damaged label side file": (
        [*FIT, "--data.init_args.label=broken"],
        r"data/train\.labels/broken\.h5: not a readable HDF5 side file"),
    "label: name that is no file name": (
        [*LABEL, "--name", "a/b"], r"name: 'a/b' is not a plain name .*<store>\.labels/"),
    "label: features name that is no file name": (
        [*LABEL, "--caches.features", "../up"],
        r"caches\.features: '\.\./up' is not a plain name"),
    "label: broken encoder checkpoint": (
        [*LABEL, "--encoder", "{name: mini_clip, checkpoint: corrupt.ckpt}"],
        r"encoder\.checkpoint: corrupt\.ckpt is not a readable checkpoint"),
    "collect: expert of another game": (
        [*PICKUP, "--expert", "maze_bfs"],
        r"expert: MazeBFSExpert drives MazeEnv envs, not arp/PickUpCup-train-v0 "
        r"\(a PickUpCupEnv\); experts for it: pickup_cup_script"),
    "collect: a split on an env the expert cannot drive": (
        [*COLLECT, "--splits", "{train: {episodes: 1, env: arp/CoinRun-test-v0}}"],
        r"expert: MazeBFSExpert drives MazeEnv envs, not arp/CoinRun-test-v0 \(a CoinRunEnv\); "
        r"experts for it: coinrun_planner"),
    "collect: unknown env of a split": (
        [*COLLECT, "--splits", "{train: {episodes: 1, env: arp/Nope-v0}}"],
        r"splits\.train\.env: unknown env 'arp/Nope-v0'; registered envs: arp/"),
    "collect: Pick Up Cup colour that does not exist": (
        [*PICKUP, "--env_kwargs", "{variant: teal.yaml}"],
        r"teal\.yaml: target\.colours: unknown colour 'teal'; expected one of red, blue"),
    "collect: Pick Up Cup region whose bounds overlap": (
        [*PICKUP, "--env_kwargs", "{variant: reversed.yaml}"],
        r"reversed\.yaml: target\.region must be \[low, high\] fractions with "
        r"0 <= low < high <= 1, got \[0\.6, 0\.4\]"),
    "collect: Pick Up Cup cups of one colour": (
        [*PICKUP, "--env_kwargs", "{variant: shared.yaml}"],
        r"shared\.yaml: distractor\.colours must differ from the target's, both have red"),
    "collect: missing Pick Up Cup variant file": (
        [*PICKUP, "--env_kwargs", "{variant: none.yaml}"],
        r"none\.yaml: pickup_cup variant file not found"),
    "reward-map: unknown env": (
        [*REWARD_MAP, "--envs", "[arp/Nope-v0]"],
        r"envs: unknown env 'arp/Nope-v0'; registered envs: arp/"),
    "reward-map: no placements and no expert": (
        [*REWARD_MAP, "--envs", "[arp/MazeI-train-v0, arp/CoinRun-train-v0]"],
        r"envs: arp/CoinRun-train-v0 has no agent placements; give `expert`"),
    "reward-map: expert of another game": (
        [*REWARD_MAP, "--envs", "[arp/PickUpCup-train-v0]", "--expert", "maze_bfs"],
        r"expert: MazeBFSExpert drives MazeEnv envs, not arp/PickUpCup-train-v0"),
    "reward-map: distractor expert of another game": (
        [*REWARD_MAP, "--envs", "[arp/PickUpCup-train-v0]", "--expert", "pickup_cup_script",
         "--distractor_expert", "coinrun_planner"],
        r"distractor_expert: CoinRunPlannerExpert drives CoinRunEnv envs, not "
        r"arp/PickUpCup-train-v0 \(a PickUpCupEnv\); experts for it: pickup_cup_script"),
    "reward-map: broken encoder checkpoint": (
        [*REWARD_MAP, "--envs", "[arp/MazeI-train-v0]", "--encoder",
         "{name: mini_clip, checkpoint: corrupt.ckpt}"],
        r"encoder\.checkpoint: corrupt\.ckpt is not a readable checkpoint \(truncated or "
        r"corrupt\)"),
    "reward-map: unknown expert": (
        [*REWARD_MAP, "--envs", "[arp/CoinRun-train-v0]", "--expert", "coinrun_planer"],
        r"unknown expert 'coinrun_planer'"),
    "reward-map: no levels": (
        [*REWARD_MAP, "--envs", "[arp/MazeI-train-v0]", "--levels", "0"],
        r"levels must be at least 1, got 0"),
}


@pytest.fixture
def workspace(tmp_path, monkeypatch):
    """A folder with a labelled store (and side files made for another store, one damaged),
    a corrupt store and checkpoint, a config with a misspelled key, a broken YAML file and
    broken Pick Up Cup variants; the commands run from it."""
    monkeypatch.chdir(tmp_path)
    store = write_tiny_store(tmp_path / "data" / "train.h5")
    other = write_tiny_store(tmp_path / "other.h5", seed=1, label="stale")  # other actions
    write_step_group(other, "features", "stale", np.zeros((16, 4), np.float32), {})
    for group in ("labels", "features"):
        side_file(store, group, "stale").parent.mkdir(exist_ok=True)
        side_file(other, group, "stale").rename(side_file(store, group, "stale"))
    side_file(store, "labels", "broken").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    shutil.rmtree(tmp_path / "other.labels")
    shutil.rmtree(tmp_path / "other.features")
    other.unlink()
    for name, body in VARIANTS.items():
        (tmp_path / name).write_text(f"instruction: lift it.\n{body}\n")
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
    assert "did you mean 'transformer.width'" in str(info.value)
    assert "Does not validate against any of the Union subtypes" in str(info.value.__cause__)
