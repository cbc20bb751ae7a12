"""arp_lightning/evaluation/return_sensitivity.py (``arp return-sensitivity``, and
bench/bench_return_sensitivity.py over many runs): the last step's actions of a Decision
Transformer and of a world model, the distances they are compared by, and the measure on a
policy's windows."""

import pytest
import torch

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.evaluation.return_sensitivity import (
    action_distance,
    continuous,
    last_step_actions,
    return_sensitivity,
)
from tests.bench_scripts import bench_script

bench_train = bench_script("bench_train")
bench = bench_script("bench_return_sensitivity")


def windows_and_policy(tmp_path, model_kind: str):
    setup = bench_train.setup_of(model_kind, "frames")
    store = bench_train.synthetic_store(tmp_path / "s.h5", setup, episodes=3)
    data = {**setup.data, "val": str(store)}
    dataset = TrajectoryWindows(str(store), data["label"], None, data.get("context_length", 4),
                                data.get("frame_stack", 1))
    batch = dataset.__getitems__(list(range(len(dataset))))
    return batch, bench_train.model(setup).eval(), data


def test_moves_are_compared_by_distance_and_distributions_by_total_variation():
    moves = torch.tensor([[0.0, 0.0], [3.0, 4.0]])
    assert action_distance(moves, torch.zeros(2, 2), moves=True) == {"l2": 2.5}
    probs, flipped = torch.tensor([[1.0, 0.0], [0.5, 0.5]]), torch.tensor([[0.0, 1.0], [0.5, 0.5]])
    assert action_distance(probs, flipped, moves=False) == {"tv": 0.5, "argmax_changed": 0.5}


def test_a_world_models_moves_are_clipped_and_move_with_its_return(tmp_path):
    batch, policy, _ = windows_and_policy(tmp_path, "arp_rssm")
    assert continuous(policy)
    base = last_step_actions(policy, batch, chunk=5)
    assert base.shape == (len(batch["mask"]), 4) and base.abs().max() <= 1.0
    shifted = last_step_actions(policy, {**batch, "returns": batch["returns"] + 1.0})
    assert action_distance(base, base, moves=True) == {"l2": 0.0}
    assert action_distance(base, shifted, moves=True)["l2"] > 0  # the posterior reads R_t


def test_a_decision_transformers_last_step_is_an_action_distribution(tmp_path):
    batch, policy, _ = windows_and_policy(tmp_path, "arp_dt")
    assert not continuous(policy)
    probs = last_step_actions(policy, batch, chunk=7)
    assert probs.shape == (len(batch["mask"]), 15)
    assert torch.allclose(probs.sum(-1), torch.ones(len(probs)))
    assert action_distance(probs, probs, moves=False) == {"tv": 0.0, "argmax_changed": 0.0}


def test_the_measure_moves_with_the_return_only_where_the_policy_reads_it(tmp_path):
    _, policy, data = windows_and_policy(tmp_path, "arp_dt")
    measured = return_sensitivity(policy, data, windows=16, seed=0)
    assert set(measured) == {"permuted", "shifted", "frame"}
    assert measured == return_sensitivity(policy, data, windows=16, seed=0)
    assert measured["shifted"]["tv"] > 0 and measured["frame"]["tv"] > 0
    with torch.no_grad():  # a return embedding of zero: R_t reaches nothing
        policy.embed_condition.weight.zero_()
        if policy.embed_condition.bias is not None:
            policy.embed_condition.bias.zero_()
    blind = return_sensitivity(policy, data, windows=16, seed=0)
    assert blind["permuted"]["tv"] == blind["shifted"]["tv"] == 0.0
    assert blind["frame"]["tv"] > 0


def test_the_bench_refuses_a_policy_that_reads_no_return(tmp_path, monkeypatch):
    _, policy, _ = windows_and_policy(tmp_path, "arp_rssm")
    policy.hparams.conditioning = "none"
    monkeypatch.setattr(bench, "load_policy", lambda ckpt: (policy, {}))
    with pytest.raises(SystemExit, match=r"^runs: the policy of .*final.ckpt is conditioned on "
                                         r"'none', not on a return R_t; the return sensitivity"):
        bench.sensitivity(tmp_path / "final.ckpt", windows=4)
