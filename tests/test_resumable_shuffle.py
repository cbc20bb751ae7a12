"""A fit resumed from its checkpoint trains as if it had never stopped
(:mod:`arp_lightning.data.resumable_shuffle`)."""

import json
import random
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import RandomSampler

from arp_lightning.cli import run
from arp_lightning.data.resumable_shuffle import (
    ResumableRandomSampler,
    random_states,
    set_random_states,
)
from tests.tiny_store import write_tiny_store

ROOT = Path(__file__).resolve().parents[1]
TINY_CNN = json.dumps({"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2})
BATCHES_PER_EPOCH = 4  # the tiny store's 16 windows in batches of 4
AUGMENT = json.dumps({"hue": 0.05, "degrees": 5.0, "shift": 1})


def test_the_sampler_draws_as_randomsampler_does_and_replays_a_seed_past_an_index():
    torch.manual_seed(3)
    expected = list(RandomSampler(range(10)))
    after = torch.get_rng_state()
    torch.manual_seed(3)
    sampler = ResumableRandomSampler(range(10))
    assert list(sampler) == expected
    assert torch.equal(torch.get_rng_state(), after)
    states = random_states()
    torch.manual_seed(99)
    np.random.seed(99)
    random.seed(99)
    sampler.resume(sampler.seed, 4, states)
    assert list(sampler) == expected[4:]
    assert torch.equal(torch.get_rng_state(), states["torch"])  # put back, nothing drawn
    assert np.random.get_state()[1].tolist() == states["numpy"][1]
    assert random.getstate() == states["python"]
    assert list(sampler) != expected  # and then a new permutation, drawn as usual


def test_random_states_survive_a_weights_only_checkpoint(tmp_path):
    torch.save({"states": random_states()}, tmp_path / "c.ckpt")
    states = torch.load(tmp_path / "c.ckpt", weights_only=True)["states"]
    expected = torch.rand(3), np.random.rand(3), random.random()
    set_random_states(states)
    assert torch.equal(torch.rand(3), expected[0])
    assert np.array_equal(np.random.rand(3), expected[1]) and random.random() == expected[2]


def _fit(tmp_path: Path, name: str, workers: int, augment: bool,
         *extra: str) -> dict[str, torch.Tensor]:
    store = tmp_path / "train.h5"
    if not store.exists():
        write_tiny_store(store)
    callbacks = [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"save_last": True, "every_n_train_steps": 1}}]
    cli = run([
        "fit", "--config", str(ROOT / "configs/tasks/maze_i/fit.yaml"),
        "--config", str(ROOT / "configs/methods/arp_dt.yaml"), "--trainer.max_epochs=3",
        "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
        f"--trainer.logger.init_args.save_dir={tmp_path / 'runs'}", "--seed_everything=7",
        f"--trainer.logger.init_args.name={name}", f"--data.init_args.train={store}",
        f"--data.init_args.val={store}", "--data.init_args.features=null",
        f"--data.init_args.num_workers={workers}", "--data.init_args.batch_size=4",
        f"--data.init_args.augment={AUGMENT if augment else 'null'}",
        f"--model.init_args.obs_encoder={TINY_CNN}", "--model.init_args.transformer.width=16",
        "--model.init_args.transformer.heads=2",
        f"--trainer.callbacks={json.dumps(callbacks)}", *extra,
    ])
    return {k: v.detach().clone() for k, v in cli.model.state_dict().items()}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("uninterrupted")
    return {(workers, augment): _fit(folder, f"w{workers}{augment}", workers, augment)
            for workers in (0, 2) for augment in (False, True)}


@pytest.mark.parametrize("augment", [False, True], ids=["plain", "augmented"])
@pytest.mark.parametrize("workers", [0, 2])
@pytest.mark.parametrize("step", [BATCHES_PER_EPOCH + 2, BATCHES_PER_EPOCH + 1, BATCHES_PER_EPOCH],
                         ids=["inside an epoch", "at an odd batch", "at an epoch's end"])
def test_a_stopped_fit_resumed_from_last_ends_with_the_uninterrupted_weights(
        tmp_path, uninterrupted, step, workers, augment):
    """Stopped at ``step`` (its checkpoint kept), then resumed: every weight is the
    uninterrupted fit's, bit for bit, windows augmented in the workers or not (at an odd
    batch, the stopped epoch's rest starts on the other worker's stream)."""
    crash = json.dumps({"class_path": "tests.tiny_lightning.Crash", "init_args": {"step": step}})
    with pytest.raises(RuntimeError, match=f"stopped at step {step}"):
        _fit(tmp_path, "stopped", workers, augment, f"--trainer.callbacks+={crash}")
    last = tmp_path / "runs/stopped/version_0/checkpoints/last.ckpt"
    saved = torch.load(last, weights_only=True)
    assert saved["global_step"] == step
    resumed = _fit(tmp_path, "stopped", workers, augment, "--ckpt_path", str(last))
    expected = uninterrupted[workers, augment]
    assert resumed.keys() == expected.keys()
    assert all(torch.equal(resumed[k], expected[k]) for k in expected)


def test_a_fit_stopped_twice_ends_with_the_uninterrupted_weights(tmp_path, uninterrupted):
    """Resumed, stopped again an epoch on at another worker's batch, resumed again: still
    the uninterrupted weights (the second checkpoint keeps the first fit's worker seed)."""
    last = tmp_path / "runs/stopped/version_0/checkpoints/last.ckpt"
    for step in (BATCHES_PER_EPOCH + 1, 2 * BATCHES_PER_EPOCH + 1):
        crash = json.dumps({"class_path": "tests.tiny_lightning.Crash",
                            "init_args": {"step": step}})
        resume = ("--ckpt_path", str(last)) if last.exists() else ()
        with pytest.raises(RuntimeError, match=f"stopped at step {step}"):
            _fit(tmp_path, "stopped", 2, True, f"--trainer.callbacks+={crash}", *resume)
    resumed = _fit(tmp_path, "stopped", 2, True, "--ckpt_path", str(last))
    expected = uninterrupted[2, True]
    assert all(torch.equal(resumed[k], expected[k]) for k in expected)
