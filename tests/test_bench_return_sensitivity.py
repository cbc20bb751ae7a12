"""bench/bench_return_sensitivity.py: the last step's actions of a Decision Transformer and of
a world model, and the distances it compares them by."""

import pytest
import torch

from arp_lightning.data.datamodule import TrajectoryWindows
from tests.bench_scripts import bench_script

bench_train = bench_script("bench_train")
bench = bench_script("bench_return_sensitivity")


def windows_and_policy(tmp_path, model_kind: str):
    setup = bench_train.setup_of(model_kind, "frames")
    store = bench_train.synthetic_store(tmp_path / "s.h5", setup, episodes=3)
    data = setup.data
    dataset = TrajectoryWindows(str(store), data["label"], None, data.get("context_length", 4),
                                data.get("frame_stack", 1))
    batch = dataset.__getitems__(list(range(len(dataset))))
    return batch, bench_train.model(setup).eval()


def test_compare_measures_moves_by_distance_and_distributions_by_total_variation():
    moves = torch.tensor([[0.0, 0.0], [3.0, 4.0]])
    assert bench.compare(moves, torch.zeros(2, 2), moves=True) == {"l2": 2.5}
    probs, flipped = torch.tensor([[1.0, 0.0], [0.5, 0.5]]), torch.tensor([[0.0, 1.0], [0.5, 0.5]])
    assert bench.compare(probs, flipped, moves=False) == {"tv": 0.5, "argmax_changed": 0.5}


def test_a_world_models_moves_are_clipped_and_move_with_its_return(tmp_path):
    batch, policy = windows_and_policy(tmp_path, "arp_rssm")
    assert bench.continuous(policy)
    base = bench.last_step_actions(policy, batch, chunk=5)
    assert base.shape == (len(batch["mask"]), 4) and base.abs().max() <= 1.0
    shifted = bench.last_step_actions(policy, {**batch, "returns": batch["returns"] + 1.0})
    assert bench.compare(base, base, moves=True) == {"l2": 0.0}
    assert bench.compare(base, shifted, moves=True)["l2"] > 0  # the posterior reads R_t


def test_a_decision_transformers_last_step_is_an_action_distribution(tmp_path):
    batch, policy = windows_and_policy(tmp_path, "arp_dt")
    assert not bench.continuous(policy)
    probs = bench.last_step_actions(policy, batch, chunk=7)
    assert probs.shape == (len(batch["mask"]), 15)
    assert torch.allclose(probs.sum(-1), torch.ones(len(probs)))
    assert bench.compare(probs, probs, moves=False) == {"tv": 0.0, "argmax_changed": 0.0}


def test_a_policy_that_reads_no_return_is_refused(tmp_path, monkeypatch):
    _, policy = windows_and_policy(tmp_path, "arp_rssm")
    policy.hparams.conditioning = "none"
    monkeypatch.setattr(bench, "load_policy", lambda ckpt: (policy, {}))
    with pytest.raises(SystemExit, match="model.conditioning is 'none'; it reads no return"):
        bench.sensitivity(tmp_path / "final.ckpt", windows=4)
