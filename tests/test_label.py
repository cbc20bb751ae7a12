import hashlib
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from arp_lightning.cli import main
from arp_lightning.encoder import build_encoder
from arp_lightning.returns import (
    auto_return_scale,
    min_normalized,
    normalized_returns,
    return_decrement,
    return_normalization,
    returns_to_go,
)
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning.stages import label as label_module
from arp_lightning.stages.label import ReturnSettings, label
from arp_lightning.stages.label_caches import Caches
from arp_lightning.store import TrajectoryStore
from tests.store_fixtures import write_store

ENCODER = {"name": "mini_clip", "checkpoint": None, "batch_size": 4}


@pytest.fixture
def stores(tmp_path):
    train, test = tmp_path / "train.h5", tmp_path / "test.h5"
    write_store(train, lengths=(5, 3, 7))
    write_store(test, lengths=(4, 6))
    return str(train), str(test)


@pytest.fixture(scope="module")
def encoder():
    return build_encoder(ENCODER)


def test_returns_to_go_for_gamma_one_and_below():
    r = np.array([1.0, 2.0, 3.0, 10.0, 20.0], np.float32)
    offsets = np.array([0, 3, 5])
    assert returns_to_go(r, offsets).tolist() == [6.0, 5.0, 3.0, 30.0, 20.0]
    assert np.allclose(returns_to_go(r, offsets, 0.5), [1 + 0.5 * (2 + 0.5 * 3), 2 + 1.5, 3,
                                                        10 + 10, 20])
    shifted = min_normalized(r, float(r.min()))
    assert shifted.tolist() == [0.0, 1.0, 2.0, 9.0, 19.0]
    assert returns_to_go(shifted, offsets).tolist() == [3.0, 3.0, 2.0, 28.0, 19.0]
    assert auto_return_scale(np.array([3.0, 28.0])) == 100.0
    assert auto_return_scale(np.zeros(3)) == 1.0


def test_the_labels_normalization_comes_from_the_training_rewards():
    r = np.array([1.0, 2.0, 3.0, 10.0, 20.0], np.float32)
    offsets = np.array([0, 3, 5])
    assert return_normalization(r, offsets, 1.0, True, None) == (1.0, 100.0)  # max R_t 28
    assert return_normalization(r, offsets, 1.0, False, None) == (0.0, 100.0)  # max R_t 30
    assert return_normalization(r, offsets, 1.0, True, 50.0) == (1.0, 50.0)
    # the max shift: r - 20 = (-19, -18, -17, -10, 0), so R_t = (-54, -35, -17, -10, 0): the
    # longer the way to go, the lower the return
    assert return_normalization(r, offsets, 1.0, False, None, subtract_max=True) == (20.0, 100.0)
    assert normalized_returns(r, offsets, 20.0, 100.0, 1.0).tolist() == pytest.approx(
        [-0.54, -0.35, -0.17, -0.10, 0.0])
    assert normalized_returns(r, offsets, 1.0, 100.0, 1.0).tolist() == pytest.approx(
        [0.03, 0.03, 0.02, 0.28, 0.19])


def test_labels_equal_a_direct_computation(stores, encoder):
    made = label(list(stores), encoder=ENCODER, caches=Caches(features="clip"))
    train = TrajectoryStore(stores[0])
    frames = train.read("frames")
    text_emb = encoder.encode_text([train.instruction])[0]
    img_emb = encoder.encode_images(frames)
    expected = build_reward("cosine")(img_emb, text_emb).numpy()
    reward = train.read("labels/arp/reward")
    assert np.allclose(reward, expected, atol=1e-4)
    attrs = train.label_attrs("arp")
    offset, scale = attrs["reward_offset"], attrs["return_scale"]
    assert np.isclose(offset, expected.min(), atol=1e-4)
    returns = returns_to_go(expected - offset, train.offsets) / scale
    assert np.allclose(train.read("labels/arp/return"), returns, atol=1e-4)
    assert train.read("labels/arp/return").max() <= 1.0
    assert attrs["instruction"] == "collect the coin" and attrs["gamma"] == 1.0
    assert json.loads(attrs["reward"]) == {"name": "cosine", "scale": 100.0}
    assert np.allclose(train.read("features/clip"), img_emb.numpy(), atol=1e-5)
    # the test store uses the training store's offset and scale
    test = TrajectoryStore(stores[1])
    assert test.label_attrs("arp")["reward_offset"] == offset
    step = return_decrement(reward[0], attrs)
    assert np.isclose(train.read("labels/arp/return")[0] - step,
                      train.read("labels/arp/return")[1], atol=1e-5)
    # what the stage returns is what it wrote: the fingerprints and the task's instruction
    assert made.fingerprints == [attrs["fingerprint"], test.label_attrs("arp")["fingerprint"]]
    assert made.instruction == train.instruction == "collect the coin"


def test_labelling_and_the_online_path_give_the_same_rewards(stores, encoder):
    label([stores[0]], encoder=ENCODER, batch_size=3)
    store = TrajectoryStore(stores[0])
    online = RewardModel(encoder, build_reward("cosine"), store.instruction)
    for e in range(store.num_episodes):
        frames = store.episode(e).frames
        assert np.allclose(online.rewards(frames).numpy(),
                           store.read("labels/arp/reward", episode=e), atol=1e-5)


def test_gamma_and_no_min_normalization(stores):
    label([stores[0]], encoder=ENCODER,
          returns=ReturnSettings(gamma=0.9, subtract_min=False, return_scale=10.0))
    store = TrajectoryStore(stores[0])
    r = store.read("labels/arp/reward")
    assert store.label_attrs("arp")["reward_offset"] == 0.0
    assert np.allclose(store.read("labels/arp/return"), returns_to_go(r, store.offsets, 0.9) / 10,
                       atol=1e-5)


def test_the_max_shift_gives_returns_that_fall_with_the_steps_to_go(stores):
    with pytest.raises(ValueError, match="subtract_min and subtract_max"):
        label([stores[0]], encoder=ENCODER, returns=ReturnSettings(subtract_max=True))
    label([stores[0]], encoder=ENCODER,
          returns=ReturnSettings(subtract_min=False, subtract_max=True))
    store = TrajectoryStore(stores[0])
    r = store.read("labels/arp/reward")
    attrs = store.label_attrs("arp")
    assert attrs["subtract_max"] and attrs["reward_offset"] == pytest.approx(r.max())
    returns = store.read("labels/arp/return")
    assert (returns <= 0).all()
    assert np.allclose(returns, returns_to_go(r - r.max(), store.offsets) / attrs["return_scale"],
                       atol=1e-5)


def test_caching_skips_and_recomputes_on_any_change(stores, monkeypatch):
    calls = []
    real = label_module.compute_rewards
    monkeypatch.setattr(label_module, "compute_rewards",
                        lambda store, *a, **kw: calls.append(store.path.name)
                        or real(store, *a, **kw))
    label([stores[0]], encoder=ENCODER)
    assert calls == ["train.h5"]
    label([stores[0]], encoder=ENCODER)
    assert calls == ["train.h5"], "an unchanged label must not run the encoder"
    label([stores[0]], encoder=ENCODER, returns=ReturnSettings(gamma=0.5))
    assert calls == ["train.h5"], "returns change, rewards are reused"
    assert TrajectoryStore(stores[0]).label_attrs("arp")["gamma"] == 0.5
    for change in ({"encoder": {**ENCODER, "seed": 1}},
                   {"reward": {"name": "cosine", "scale": 10.0}},
                   {"instruction": "collect the key"}):
        before = len(calls)
        label([stores[0]], **{"encoder": ENCODER, **change})
        assert len(calls) == before + 1, change
    label([stores[0]], encoder=ENCODER, instruction="collect the key", force=True)
    assert len(calls) == 5


def test_goal_image_labels_use_each_episodes_final_frame(stores, encoder):
    label([stores[0]], name="gc", encoder=ENCODER, reward={"name": "goal_image"})
    store = TrajectoryStore(stores[0])
    ep = store.episode(1)
    online = RewardModel(encoder, build_reward("goal_image"), ep.final_frame)
    assert np.allclose(store.read("labels/gc/reward", episode=1), online.rewards(ep.frames),
                       atol=1e-4)


def test_report_writes_curves_and_reward_quality(stores, tmp_path):
    report = tmp_path / "report"
    label(list(stores), encoder=ENCODER, report_dir=str(report), plot_episodes=2)
    quality = json.loads((report / "reward_quality.json").read_text())
    assert set(quality) == set(stores)
    assert all(-1.0 <= q["spearman"] <= 1.0 for q in quality.values())
    assert all(len(q["lift_before_goal"]) == 10 for q in quality.values())
    assert (report / "reward_curves_train.png").stat().st_size > 1000
    assert any((report / "tensorboard").iterdir())


def test_lift_before_goal_is_the_last_rewards_above_their_episode_mean():
    from arp_lightning.reward_curves import lift_before_goal

    episodes = [np.array([0.0, 0.0, 0.0, 4.0]), np.array([1.0, 3.0])]  # means 1 and 2
    lift = lift_before_goal(episodes, steps=4)
    assert lift[:2] == [pytest.approx((3.0 + 1.0) / 2), pytest.approx((-1.0 - 1.0) / 2)]
    assert lift[2:] == [pytest.approx(-1.0), pytest.approx(-1.0)]  # only the longer episode


def test_episode_spearman_is_one_for_a_reward_rising_to_the_goal():
    from arp_lightning.reward_curves import episode_spearman

    assert episode_spearman(np.array([0.1, 0.5, 0.7, 2.0])) == pytest.approx(1.0, abs=1e-5)
    assert episode_spearman(np.array([3.0, 2.0, 1.0])) == pytest.approx(-1.0, abs=1e-5)
    assert np.isnan(episode_spearman(np.ones(5)))


def test_cli_errors_are_one_line(stores, tmp_path, capsys):
    with pytest.raises(SystemExit, match="store not found"):
        main(["label", "--stores", f"[{tmp_path / 'missing.h5'}]"])
    with pytest.raises(SystemExit, match="mini-CLIP checkpoint .* not found"):
        main(["label", "--stores", f"[{stores[0]}]", "--encoder",
              f"{{name: mini_clip, checkpoint: {tmp_path / 'none.pt'}}}"])
    with pytest.raises(SystemExit, match="unknown reward 'cosin'"):
        main(["label", "--stores", f"[{stores[0]}]", "--encoder", json.dumps(ENCODER),
              "--reward", "{name: cosin}"])


def test_label_from_the_cli_with_a_config(stores, tmp_path):
    config = tmp_path / "label.yaml"
    config.write_text(f"stores: [{stores[0]}]\nname: cli\nencoder: {json.dumps(ENCODER)}\n")
    main(["label", "--config", str(config), "--returns.gamma", "0.99"])
    assert TrajectoryStore(stores[0]).label_attrs("cli")["gamma"] == pytest.approx(0.99)
    assert torch.is_tensor(torch.from_numpy(TrajectoryStore(stores[0]).read("labels/cli/return")))


def test_labels_are_the_same_bits_whatever_the_frames_read_at_a_time(stores):
    """The encoder's batches start at the same absolute frames (multiples of its batch size,
    16 here) however many frames label reads at a time, so the values are bit-identical
    (batches of 7 give other float roundings than one of 15)."""
    encoder = {**ENCODER, "batch_size": 16}
    label([stores[0]], encoder=encoder, caches=Caches(features="clip"), batch_size=256)
    store = TrajectoryStore(stores[0])
    first = store.read("labels/arp/reward"), store.read("features/clip")
    for batch_size in (7, 3):
        label([stores[0]], encoder=encoder, caches=Caches(features="clip"), batch_size=batch_size,
              force=True)
        np.testing.assert_array_equal(store.read("labels/arp/reward"), first[0])
        np.testing.assert_array_equal(store.read("features/clip"), first[1])


def test_label_on_an_older_store_with_labels_inside_writes_side_files(stores):
    path = Path(stores[0])
    with h5py.File(path, "r+") as f:  # as arp-lightning wrote labels before side files
        f.create_dataset("labels/arp/reward", data=np.zeros(15, np.float32))
        f.create_dataset("labels/arp/return", data=np.zeros(15, np.float32))
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    label([stores[0]], encoder=ENCODER, caches=Caches(features="clip"))
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before
    assert sorted(p.name for p in path.parent.glob("train.*/*.h5")) == ["arp.h5", "clip.h5"]
    store = TrajectoryStore(path)
    assert store.read("labels/arp/reward").std() > 0  # the side file's, not the zeros inside
    assert store.label_attrs("arp")["encoder_fingerprint"]
