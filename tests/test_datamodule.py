import numpy as np
import pytest
import torch

from arp_lightning.data.datamodule import (
    Augmentation,
    TrajectoryDataModule,
    TrajectoryWindows,
    shifted,
)
from arp_lightning.models.policy import stack_frames
from arp_lightning.store import StoreError, write_step_group
from tests.tiny_store import write_tiny_store


@pytest.fixture
def store(tmp_path):
    return write_tiny_store(tmp_path / "train.h5")


def frame_value(sample_frames):
    """The fill value of each stacked frame: [K, S]."""
    return sample_frames[..., 0, 0, 0].to(torch.int64)


def test_window_at_episode_start_is_padded_and_masked(store):
    ds = TrajectoryWindows(store, "arp", context_length=4, frame_stack=2)
    first_of_episode_1 = 3  # episode 0 has 3 steps
    s = ds[first_of_episode_1 + 1]  # step t=1 of episode 1
    assert s["mask"].tolist() == [False, False, True, True]
    assert s["timesteps"].tolist() == [0, 0, 0, 1]
    assert s["returns"].tolist() == [0, 0, 6, 5]
    # frame values 10 * e + t + 1 for e = 1; zeros before the episode, never repeats
    assert frame_value(s["frames"]).tolist() == [[0, 0], [0, 0], [0, 11], [11, 12]]


def test_window_inside_episode_is_full(store):
    ds = TrajectoryWindows(store, "arp", context_length=4, frame_stack=1)
    s = ds[3 + 5]  # last step (t=5) of episode 1
    assert s["mask"].all()
    assert s["timesteps"].tolist() == [2, 3, 4, 5]
    assert frame_value(s["frames"])[:, 0].tolist() == [13, 14, 15, 16]
    actions = ds.store.read("actions", episode=1)
    assert s["actions"].tolist() == actions[2:6].tolist()


def test_every_step_is_one_sample_and_goal_is_final_frame(store):
    ds = TrajectoryWindows(store, "arp", context_length=2, goal=True)
    assert len(ds) == 16
    assert int(ds[0]["goal"][0, 0, 0]) == 4  # episode 0: final frame o_3 -> value 4
    assert int(ds[15]["goal"][0, 0, 0]) == 36


def test_stack_frames_zeroes_invalid_entries():
    per_frame = torch.arange(1, 6, dtype=torch.float32)[None, :, None]  # [1, 5, 1]
    valid = torch.tensor([[False, True, True, True, True]])
    out = stack_frames(per_frame, valid, 2)  # K = 4
    assert out[0, :, :, 0].tolist() == [[0, 2], [2, 3], [3, 4], [4, 5]]


def test_augmentation_is_consistent_within_a_window(store):
    frames = torch.full((4, 16, 16, 3), 100, dtype=torch.uint8)
    frames[:, :, :8, 0] = 200
    out = Augmentation(degrees=0.0)(frames, torch.Generator().manual_seed(0))
    assert out.dtype == torch.uint8 and not torch.equal(out, frames)
    assert all(torch.equal(out[0], out[i]) for i in range(4))
    assert out.float().mean() > 20  # jitter on [0, 1] values, not near black


def test_a_shift_moves_the_frame_and_repeats_its_border():
    x = torch.arange(16.0).view(1, 1, 4, 4)
    out = shifted(x, 1, -2, 2)  # one right, two up
    assert torch.equal(out[0, 0, :2, 1:], x[0, 0, 2:, :3])
    assert torch.equal(out[0, 0, :, 0], out[0, 0, :, 1])  # the left border repeated
    assert torch.equal(out[0, 0, 2:], out[0, 0, 1:2].expand(2, 4))  # the bottom row repeated


def test_a_shift_is_one_draw_per_window_and_stays_out_of_old_records():
    frames = torch.zeros((3, 16, 16, 3), dtype=torch.uint8)
    frames[:, 6:10, 6:10] = 255  # a white square in the middle
    plain = dict(brightness=0.0, contrast=0.0, saturation=0.0, hue=0.0, degrees=0.0)
    moved = [Augmentation(**plain, shift=4)(frames, torch.Generator().manual_seed(seed))
             for seed in range(6)]
    assert all(torch.equal(out[0], out[i]) for out in moved for i in range(3))
    assert all(int(out[0].sum()) == int(frames[0].sum()) for out in moved)  # moved, not cut
    assert len({tuple(out[0, :, :, 0].nonzero()[0].tolist()) for out in moved}) > 1
    assert torch.equal(Augmentation(**plain)(frames), frames)
    assert "shift" not in Augmentation().record()  # caches drawn before shifts keep theirs
    assert Augmentation(shift=4).record()["shift"] == 4


def test_features_cache_is_read_instead_of_frames(store):
    feats = np.arange(16 * 3, dtype=np.float32).reshape(16, 3)
    write_step_group(store, "features", "clip", feats, {})
    ds = TrajectoryWindows(store, "arp", features="clip", context_length=2)
    s = ds[1]
    assert "frames" not in s
    assert s["features"].shape == (2, 1, 3)
    assert s["features"][:, 0].tolist() == [feats[0].tolist(), feats[1].tolist()]


def test_clear_errors(store):
    with pytest.raises(StoreError, match="no label 'nope'"):
        TrajectoryWindows(store, "nope")
    with pytest.raises(StoreError, match="no cached features 'clip'"):
        TrajectoryWindows(store, "arp", features="clip")
    with pytest.raises(StoreError, match="no cached features 'clip_augmented' "
                                         r"\(run `arp label` with caches\.augment_patch_tokens"):
        TrajectoryWindows(store, "arp", features="clip", augment=Augmentation())


def test_datamodule_streams_with_workers(store):
    dm = TrajectoryDataModule(str(store), str(store), batch_size=5, num_workers=2)
    dm.setup("fit")
    batches = list(dm.train_dataloader())
    assert sum(len(b["mask"]) for b in batches) == 16
    assert batches[0]["frames"].shape == (5, 4, 1, 16, 16, 3)
    assert batches[0]["frames"].dtype == torch.uint8


def test_continuous_actions_come_as_float_vectors_zeroed_before_the_episode(tmp_path):
    from gymnasium import spaces

    from arp_lightning.store import StoreWriter

    rng = np.random.default_rng(0)
    episodes = [rng.uniform(-1, 1, (t, 4)).astype(np.float32) for t in (3, 2)]
    path = tmp_path / "box.h5"
    with StoreWriter(path, env_id="tiny", instruction="lift the cup",
                     action_space=spaces.Box(-1.0, 1.0, (4,), np.float32),
                     frame_shape=(8, 8, 3)) as writer:
        for e, actions in enumerate(episodes):
            frames = np.full((len(actions) + 1, 8, 8, 3), e, np.uint8)
            writer.add_episode(frames, actions, np.zeros(len(actions)), True, False, True, e)
    ds = TrajectoryWindows(path, None, context_length=6)  # windows longer than the episodes
    s = ds[3 + 1]  # the last step (t=1) of episode 1
    assert s["actions"].dtype == torch.float32 and s["actions"].shape == (6, 4)
    assert s["mask"].tolist() == [False] * 4 + [True] * 2
    assert not s["actions"][:4].any()
    assert torch.equal(s["actions"][4:], torch.from_numpy(episodes[1]))
    batch = ds.__getitems__([0, 2])
    assert batch["actions"].shape == (2, 6, 4)
    assert torch.equal(batch["actions"][1, 3:], torch.from_numpy(episodes[0]))


def test_the_action_space_is_the_training_store_s_read_without_a_lock(tmp_path):
    path = write_tiny_store(tmp_path / "train.h5", num_actions=7)
    dm = TrajectoryDataModule(str(path), num_workers=0)
    assert dm.action_space.n == 7  # what `arp fit` links into the model as it builds it
    assert not dm.lock.held and sorted(p.name for p in tmp_path.iterdir()) == [
        "train.h5", "train.labels"]
