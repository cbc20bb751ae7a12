import hashlib
import multiprocessing
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
import torch
from gymnasium import spaces

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.store import (
    SCHEMA_VERSION,
    StoreBusyError,
    StoreError,
    StoreLock,
    StoreWriter,
    TrajectoryStore,
    side_file,
    write_step_group,
)
from tests.store_fixtures import FRAME_SHAPE, write_store


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_round_trip_reads_exact_windows(tmp_path):
    path = tmp_path / "train.h5"
    episodes = write_store(path)
    store = TrajectoryStore(path)
    assert store.num_episodes == 3 and store.num_steps == 15
    assert store.offsets.tolist() == [0, 5, 8, 15]
    assert store.env_id == "arp/Test-v0" and store.instruction == "collect the coin"
    assert store.action_space == spaces.Discrete(15) and store.frame_shape == FRAME_SHAPE
    w = store.window(2, 3, 4)
    np.testing.assert_array_equal(w["frames"], episodes[2]["frames"][3:7])
    np.testing.assert_array_equal(w["actions"], episodes[2]["actions"][3:7])
    assert w["terminated"].tolist() == [False, False, False, True]
    ep = store.episode(1)
    np.testing.assert_array_equal(ep.final_frame, episodes[1]["frames"][-1])
    assert ep.success is False and ep.level_seed == 1001
    assert store.success.tolist() == [True, False, True]


def test_continuous_actions_round_trip(tmp_path):
    path = tmp_path / "box.h5"
    space = spaces.Box(-1.0, 1.0, (3,), np.float32)
    actions = np.arange(12, dtype=np.float32).reshape(4, 3) / 12
    with StoreWriter(path, env_id="e", instruction="i", action_space=space,
                     frame_shape=FRAME_SHAPE) as w:
        w.add_episode(np.zeros((5, *FRAME_SHAPE), np.uint8), actions, np.zeros(4), True, False,
                      True, 0)
    store = TrajectoryStore(path)
    np.testing.assert_allclose(store.window(0, 1, 2, keys=("actions",))["actions"], actions[1:3])
    assert store.action_space.shape == (3,)


def test_stores_with_a_wrist_view_round_trip_beside_the_front_frames(tmp_path):
    path = tmp_path / "two.h5"
    episodes = write_store(path, views=("wrist",))
    store = TrajectoryStore(path)
    assert store.views == ("wrist",)
    ep = store.episode(2)
    front, wrist = episodes[2]["frames"], episodes[2]["views"]["wrist"]
    np.testing.assert_array_equal(ep.frames, front[:-1])
    np.testing.assert_array_equal(ep.views["wrist"], wrist[:-1])
    np.testing.assert_array_equal(ep.final_views["wrist"], wrist[-1])
    np.testing.assert_array_equal(store.view_frames("wrist", 2), wrist)
    np.testing.assert_array_equal(store.read("views/wrist/frames", episode=2), wrist[:-1])
    w = store.window(2, 3, 4, keys=("frames", "views/wrist/frames"))
    np.testing.assert_array_equal(w["views/wrist/frames"], 255 - w["frames"])
    write_store(tmp_path / "one.h5")
    one = TrajectoryStore(tmp_path / "one.h5")  # the same front frames without the view
    np.testing.assert_array_equal(store.read("frames"), one.read("frames"))
    assert store.fingerprint != one.fingerprint
    with pytest.raises(StoreError, match=r"no view 'side'; views: \['wrist'\]"):
        store.view_frames("side", 0)


def test_intended_actions_round_trip_beside_the_executed_ones(tmp_path):
    """A store of an expert that executes mistakes keeps what it meant beside what it played;
    the windows' ``target_actions`` (what a policy imitates) read it, and the same store
    without it has another fingerprint and targets equal to its actions."""
    space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    frames = np.zeros((4, *FRAME_SHAPE), np.uint8)
    executed = np.array([[0.5, 0.5], [0.1, 0.0], [0.0, 0.2]], np.float32)
    meant = np.array([[0.6, 0.5], [0.0, 0.0], [0.0, 0.2]], np.float32)
    fingerprints = []
    for name, intended in (("with.h5", meant), ("without.h5", None)):
        with StoreWriter(tmp_path / name, env_id="e", instruction="i", action_space=space,
                         frame_shape=FRAME_SHAPE, intended_actions=intended is not None) as w:
            w.add_episode(frames, executed, np.zeros(3), True, False, True, 0,
                          intended_actions=intended)
        store = TrajectoryStore(tmp_path / name)
        fingerprints.append(store.fingerprint)
        windows = TrajectoryWindows(tmp_path / name, None, context_length=2)
        batch = windows.__getitems__([0, 1, 2])
        np.testing.assert_array_equal(batch["actions"][:, -1], executed)
        np.testing.assert_array_equal(batch["target_actions"][:, -1],
                                      executed if intended is None else meant)
    assert TrajectoryStore(tmp_path / "with.h5").intended_actions_key == "intended_actions"
    assert TrajectoryStore(tmp_path / "without.h5").intended_actions_key is None
    assert fingerprints[0] != fingerprints[1]
    with StoreWriter(tmp_path / "bad.h5", env_id="e", instruction="i", action_space=space,
                     frame_shape=FRAME_SHAPE, intended_actions=True) as w:
        with pytest.raises(StoreError, match="the store records intended_actions, the "
                                             "episode lacks them"):
            w.add_episode(frames, executed, np.zeros(3), True, False, True, 0)
        with pytest.raises(StoreError, match=r"intended_actions \(2, 2\) must have the shape "
                                             r"of actions \(3, 2\)"):
            w.add_episode(frames, executed, np.zeros(3), True, False, True, 0,
                          intended_actions=meant[:2])
        w.add_episode(frames, executed, np.zeros(3), True, False, True, 0, intended_actions=meant)
    with h5py.File(tmp_path / "bad.h5", "a") as f:
        del f["intended_actions"]
        f["intended_actions"] = meant[:, :1]
    with pytest.raises(StoreError, match=r"bad.h5: 'intended_actions' is float32 \(3, 1\), "
                                         r"'actions' float32 \(3, 2\)"):
        TrajectoryStore(tmp_path / "bad.h5")


def test_an_older_single_view_store_reads_as_before_with_no_views(tmp_path):
    """Stores written before views (the same layout as one written without them) load, with
    the fingerprint they had then, so the side files made for them stay valid."""
    path = tmp_path / "old.h5"
    episodes = write_store(path)
    with h5py.File(path, "r") as f:
        assert "views" not in f
    store = TrajectoryStore(path)
    assert store.views == () and store.fingerprint == "e65ccfe55e09cbe8"
    ep = store.episode(0)
    assert ep.views == {} and ep.final_views == {}
    np.testing.assert_array_equal(ep.frames, episodes[0]["frames"][:-1])


def test_a_writer_with_views_checks_each_episode_has_exactly_them(tmp_path):
    frames = np.zeros((4, *FRAME_SHAPE), np.uint8)
    with StoreWriter(tmp_path / "s.h5", env_id="e", instruction="i",
                     action_space=spaces.Discrete(3), frame_shape=FRAME_SHAPE,
                     views=("wrist",)) as w:
        with pytest.raises(StoreError, match=r"the episode's views are \[\], the store's "
                                             r"\['wrist'\]"):
            w.add_episode(frames, np.zeros(3), np.zeros(3), True, False, True, 0)
        with pytest.raises(StoreError, match=r"wrist must be uint8 of shape \(4, 8, 8, 3\)"):
            w.add_episode(frames, np.zeros(3), np.zeros(3), True, False, True, 0,
                          views={"wrist": frames[:3]})
        w.add_episode(frames, np.zeros(3), np.zeros(3), True, False, True, 0,
                      views={"wrist": frames})
    with pytest.raises(StoreError, match="views must be distinct names without '/'"):
        StoreWriter(tmp_path / "t.h5", env_id="e", instruction="i",
                    action_space=spaces.Discrete(3), frame_shape=FRAME_SHAPE, views=("a/b",))
    assert not (tmp_path / "t.h5.partial").exists()


def test_window_outside_episode_is_an_error(tmp_path):
    write_store(tmp_path / "s.h5")
    with pytest.raises(StoreError, match="outside episode 1 of length 3"):
        TrajectoryStore(tmp_path / "s.h5").window(1, 1, 3)


def test_add_episode_checks_shapes(tmp_path):
    with StoreWriter(tmp_path / "s.h5", env_id="e", instruction="i",
                     action_space=spaces.Discrete(3), frame_shape=FRAME_SHAPE) as w:
        with pytest.raises(StoreError, match=r"frames must be uint8 of shape \(4, 8, 8, 3\)"):
            w.add_episode(np.zeros((3, *FRAME_SHAPE), np.uint8), np.zeros(3), np.zeros(3),
                          True, False, True, 0)
        w.add_episode(np.zeros((4, *FRAME_SHAPE), np.uint8), np.zeros(3), np.zeros(3),
                      True, False, True, 0)


def test_exception_in_writer_leaves_no_file(tmp_path):
    path = tmp_path / "s.h5"
    with pytest.raises(RuntimeError):
        with StoreWriter(path, env_id="e", instruction="i", action_space=spaces.Discrete(3),
                         frame_shape=FRAME_SHAPE):
            raise RuntimeError("interrupted")
    assert not path.exists() and not (tmp_path / "s.h5.partial").exists()


def test_killed_writer_leaves_no_final_file(tmp_path):
    path = tmp_path / "s.h5"
    script = textwrap.dedent(f"""
        import os, numpy as np
        from gymnasium import spaces
        from arp_lightning.store import StoreWriter
        w = StoreWriter({str(path)!r}, env_id="e", instruction="i",
                        action_space=spaces.Discrete(3), frame_shape=(8, 8, 3))
        w.add_episode(np.zeros((4, 8, 8, 3), np.uint8), np.zeros(3), np.zeros(3),
                      True, False, True, 0)
        os.kill(os.getpid(), 9)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True)
    assert proc.returncode == -9
    assert not path.exists() and (tmp_path / "s.h5.partial").exists()
    with pytest.raises(StoreError, match="store not found .*unfinished s.h5.partial"):
        TrajectoryStore(path)
    write_store(path)  # a rerun overwrites the partial file and finishes
    assert TrajectoryStore(path).num_episodes == 3
    assert not (tmp_path / "s.h5.partial").exists()


def _corrupt(path, edit):
    with h5py.File(path, "r+") as f:
        edit(f)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda f: f.attrs.__setitem__("schema_version", SCHEMA_VERSION + 1),
         "schema version 2, this arp-lightning reads 1"),
        (lambda f: f.attrs.__delitem__("instruction"), r"missing attributes \['instruction'\]"),
        (lambda f: f.__delitem__("actions"), r"missing datasets \['actions'\]"),
        (lambda f: f["env_rewards"].resize(14, axis=0),
         "'env_rewards' has 14 steps, episodes say 15"),
        (lambda f: f["episodes/length"].__setitem__(0, 4), "offsets do not match episodes/length"),
        (lambda f: f["final_frames"].resize(2, axis=0), "'final_frames' has 2 entries for 3"),
        (lambda f: f.attrs.__setitem__("complete", False), "was not finalized"),
        (lambda f: f.create_dataset("labels/bad", data=np.zeros(3)), "'labels/bad' has 3 steps"),
        (lambda f: f["views/wrist/frames"].resize(14, axis=0),
         r"'views/wrist/frames' should be uint8 \(15, 8, 8, 3\), found uint8 \(14, 8, 8, 3\)"),
        (lambda f: f.__delitem__("views/wrist/final_frames"),
         "'views/wrist/final_frames' should be uint8 .*, found missing"),
    ],
)
def test_validation_errors_name_file_and_problem(tmp_path, edit, message):
    path = tmp_path / "s.h5"
    write_store(path, views=("wrist",))
    _corrupt(path, edit)
    with pytest.raises(StoreError, match=message) as info:
        TrajectoryStore(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_truncated_and_garbage_files_are_reported(tmp_path):
    path = tmp_path / "s.h5"
    write_store(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(StoreError, match="truncated or corrupt"):
        TrajectoryStore(path)
    path.write_bytes(os.urandom(4096))
    with pytest.raises(StoreError, match="not a readable HDF5 store"):
        TrajectoryStore(path)


def test_write_step_group_is_atomic_and_replaces(tmp_path):
    path = tmp_path / "s.h5"
    write_store(path)
    r = np.arange(15, dtype=np.float32)
    write_step_group(path, "labels", "clip", {"reward": r, "return": r[::-1]}, {"gamma": 1.0,
                     "encoder": {"name": "tiny"}})
    write_step_group(path, "labels", "clip", {"reward": r * 2, "return": r}, {"gamma": 0.5})
    write_step_group(path, "features", "clip", np.ones((15, 4), np.float16), {"dim": 4})
    store = TrajectoryStore(path)
    assert store.labels() == {"clip": {"gamma": 0.5}}
    np.testing.assert_array_equal(store.read("labels/clip/reward", episode=1), r[5:8] * 2)
    assert store.features_attrs("clip") == {"dim": 4} and store.features_attrs("x") is None
    with pytest.raises(StoreError, match="has 3 rows for 15 steps"):
        write_step_group(path, "labels", "short", {"reward": r[:3]}, {})
    with pytest.raises(StoreError, match=r"no label 'nope'; present: \['clip'\]"):
        store.label_attrs("nope")


class _Windows(torch.utils.data.Dataset):
    def __init__(self, store):
        self.store = store

    def __len__(self):
        return self.store.num_episodes

    def __getitem__(self, i):
        return self.store.window(i, 0, 3, keys=("frames",))["frames"]


def test_reader_works_from_several_worker_processes(tmp_path):
    path = tmp_path / "s.h5"
    episodes = write_store(path)
    store = TrajectoryStore(path)
    store.window(0, 0, 1)  # the parent holds an open handle; workers must open their own
    loader = torch.utils.data.DataLoader(_Windows(store), batch_size=1, num_workers=2)
    got = [b[0].numpy() for b in loader]
    for ep, frames in zip(episodes, got, strict=True):
        np.testing.assert_array_equal(frames, ep["frames"][:3])


def test_labels_can_be_written_while_this_process_reads_the_store(tmp_path):
    path = tmp_path / "s.h5"
    write_store(path)
    reader = TrajectoryStore(path)
    reader.window(0, 0, 2)
    write_step_group(path, "labels", "x", {"reward": np.zeros(15, np.float32)}, {"a": 1})
    assert reader.labels() == {"x": {"a": 1}}  # the reader reopened its handle


def test_each_step_knows_its_episode_and_index_within_it(tmp_path):
    write_store(tmp_path / "s.h5", lengths=(2, 3))
    store = TrajectoryStore(tmp_path / "s.h5")
    assert store.episode_of_step.tolist() == [0, 0, 1, 1, 1]
    assert store.step_in_episode.tolist() == [0, 1, 0, 1, 2]


def test_provenance_round_trips_and_is_empty_for_older_stores(tmp_path):
    record = {"stage": "collect", "env_kwargs": {"frame_size": 8}, "fingerprint": "abc"}
    with StoreWriter(tmp_path / "p.h5", env_id="e", instruction="i",
                     action_space=spaces.Discrete(3), frame_shape=FRAME_SHAPE,
                     provenance=record) as w:
        w.add_episode(np.zeros((4, *FRAME_SHAPE), np.uint8), np.zeros(3), np.zeros(3),
                      True, False, True, 0)
    store = TrajectoryStore(tmp_path / "p.h5")
    assert store.provenance == record and store.env_kwargs == {"frame_size": 8}
    write_store(tmp_path / "old.h5")
    old = TrajectoryStore(tmp_path / "old.h5")
    assert old.provenance == {} and old.env_kwargs == {}


def _hold(path, exclusive, held, done):
    with StoreLock([path], exclusive=exclusive):
        held.set()
        done.wait(30)


class _OtherProcess:
    """Holds a StoreLock on ``path`` in a forked child until the block ends."""

    def __init__(self, path, exclusive):
        ctx = multiprocessing.get_context("fork")
        self.held, self.done = ctx.Event(), ctx.Event()
        self.child = ctx.Process(target=_hold, args=(path, exclusive, self.held, self.done))

    def __enter__(self):
        self.child.start()
        assert self.held.wait(30)
        return self.child

    def __exit__(self, *exc):
        self.done.set()
        self.child.join(30)


def test_a_writer_beside_another_writer_or_a_reader_stops_naming_it(tmp_path):
    path = tmp_path / "s.h5"
    write_store(path)
    with _OtherProcess(path, exclusive=True) as other:
        for exclusive in (True, False):
            with pytest.raises(StoreBusyError, match=rf"s.h5: in use by `.+`, pid {other.pid}; "
                                                     "wait for it to finish, then rerun"):
                StoreLock([path], exclusive=exclusive).acquire()
        with pytest.raises(StoreBusyError, match="in use by"):
            write_step_group(path, "labels", "x", {"reward": np.zeros(15)}, {})
    with _OtherProcess(path, exclusive=False):
        with StoreLock([path], exclusive=False) as mine:  # readers share
            assert mine.held
            with pytest.raises(StoreBusyError, match="in use by"):
                StoreLock([path], exclusive=True).acquire()
    assert TrajectoryStore(path).labels() == {}
    assert not (tmp_path / "s.h5.lock").exists()  # the last holder removed it


def _lock_and_die(path):
    StoreLock([path], exclusive=True).acquire()
    os.kill(os.getpid(), 9)


def test_the_lock_is_reentrant_within_a_process_and_cleans_up(tmp_path):
    path = tmp_path / "s.h5"
    write_store(path)
    with StoreLock([path, path], exclusive=False):
        assert (tmp_path / "s.h5.lock").exists()
        write_step_group(path, "labels", "x", {"reward": np.zeros(15, np.float32)}, {})
    assert not (tmp_path / "s.h5.lock").exists()
    killed = multiprocessing.get_context("fork").Process(target=_lock_and_die, args=(path,))
    killed.start()
    killed.join(30)
    assert killed.exitcode == -9 and (tmp_path / "s.h5.lock").exists()
    with StoreLock([path], exclusive=True):  # the kernel dropped the killed holder's lock
        pass
    assert not (tmp_path / "s.h5.lock").exists()


def test_side_files_round_trip_beside_a_store_that_is_never_written(tmp_path):
    path = tmp_path / "train.h5"
    write_store(path)
    before = _sha(path)
    r = np.arange(15, dtype=np.float32)
    labels = write_step_group(path, "labels", "arp", {"reward": r, "return": -r},
                              {"gamma": 1.0, "encoder": {"name": "tiny"}})
    features = write_step_group(path, "features", "clip", np.ones((15, 4), np.float16),
                                {"kind": "embedding"})
    assert labels == tmp_path / "train.labels" / "arp.h5" == side_file(path, "labels", "arp")
    assert features == tmp_path / "train.features" / "clip.h5"
    assert _sha(path) == before
    store = TrajectoryStore(path)
    with h5py.File(labels, "r") as f:  # what a plain h5py user sees
        assert f.attrs["store"] == "train.h5" and f.attrs["store_fingerprint"] == store.fingerprint
        np.testing.assert_array_equal(f["labels/arp/return"][:], -r)
        assert dict(f["labels/arp"].attrs) == {"gamma": 1.0, "encoder": '{"name": "tiny"}'}
    with h5py.File(features, "r") as f:
        assert f["features/clip"].dtype == np.float16 and f["features/clip"].shape == (15, 4)
    assert store.labels() == {"arp": {"gamma": 1.0, "encoder": '{"name": "tiny"}'}}
    np.testing.assert_array_equal(store.read("labels/arp/reward", episode=2), r[8:])
    np.testing.assert_array_equal(store.window(1, 1, 2, ("features/clip",))["features/clip"],
                                  np.ones((2, 4), np.float16))
    assert store.features_attrs("clip") == {"kind": "embedding"}
    assert store.names("features") == ["clip"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["train.features", "train.h5",
                                                          "train.labels"]


def test_a_side_file_of_another_store_is_refused_in_one_line(tmp_path):
    path, other = tmp_path / "train.h5", tmp_path / "other" / "train.h5"
    write_store(path)
    write_store(other, lengths=(3, 5, 7))  # as many steps, other episodes
    write_step_group(other, "labels", "arp", {"reward": np.zeros(15, np.float32)}, {})
    (tmp_path / "train.labels").mkdir()
    side_file(other, "labels", "arp").rename(side_file(path, "labels", "arp"))
    store = TrajectoryStore(path)
    with pytest.raises(StoreError, match=r"train\.labels/arp\.h5: made for another store "
                                         r"\(train\.h5 of fingerprint \w+; train\.h5 has "
                                         r"\w+\); rerun `arp label`") as info:
        store.read("labels/arp/reward")
    assert "\n" not in str(info.value)
    assert store.current_attrs("labels", "arp") == {}  # what `arp label` replaces
    write_step_group(path, "labels", "arp", {"reward": np.ones(15, np.float32)}, {"a": 1})
    assert store.label_attrs("arp") == {"a": 1}


@pytest.mark.parametrize(("damage", "message"), [
    (lambda p: p.write_bytes(p.read_bytes()[:100]), "not a readable HDF5 side file"),
    (lambda p: _edit_side(p, lambda f: f["labels/arp/reward"].resize(3, axis=0)),
     "'labels/arp/reward' has 3 steps, the store has 15"),
    (lambda p: _edit_side(p, lambda f: f.move("labels/arp", "labels/x")),
     "holds no 'labels/arp'"),
    (lambda p: _edit_side(p, lambda f: f.attrs.__setitem__("side_file_version", 2)),
     "side file version 2, this arp-lightning reads 1"),
])
def test_a_damaged_side_file_is_one_line_naming_it(tmp_path, damage, message):
    path = tmp_path / "s.h5"
    write_store(path)
    side = write_step_group(path, "labels", "arp", {"reward": np.zeros(15, np.float32)}, {})
    damage(side)
    with pytest.raises(StoreError, match=message) as info:
        TrajectoryStore(path).label_attrs("arp")
    assert str(side) in str(info.value)


def _edit_side(path, edit):
    with h5py.File(path, "r+") as f:
        edit(f)


def test_names_that_are_not_plain_file_names_are_refused(tmp_path):
    write_store(tmp_path / "s.h5")
    for name in ("a/b", ".hidden", " x", ""):
        with pytest.raises(StoreError, match="is not a plain name"):
            write_step_group(tmp_path / "s.h5", "labels", name, {"r": np.zeros(15)}, {})
    with pytest.raises(StoreError, match=r"group 'label': expected one of \['labels', "):
        write_step_group(tmp_path / "s.h5", "label", "x", {"r": np.zeros(15)}, {})


def test_older_stores_with_labels_inside_read_the_same_and_are_never_written(tmp_path):
    path = tmp_path / "old.h5"
    write_store(path)
    r = np.arange(15, dtype=np.float32)
    with h5py.File(path, "r+") as f:  # as arp-lightning wrote them before side files
        g = f.create_group("labels/arp")
        g.create_dataset("reward", data=r)
        g.create_dataset("return", data=r[::-1])
        g.attrs["gamma"] = 1.0
        f.create_dataset("features/clip", data=np.ones((15, 2), np.float32))
        f.create_group("labels/.half.partial")  # an interrupted in-place write
    before = _sha(path)
    store = TrajectoryStore(path)
    assert store.labels() == {"arp": {"gamma": 1.0}} and store.names("features") == ["clip"]
    np.testing.assert_array_equal(store.read("labels/arp/return", episode=0), r[::-1][:5])
    assert store.window(0, 0, 2, ("features/clip",))["features/clip"].shape == (2, 2)
    write_step_group(path, "labels", "arp", {"reward": r * 2, "return": r}, {"gamma": 0.5})
    assert _sha(path) == before  # the side file now wins
    assert store.label_attrs("arp") == {"gamma": 0.5}
    np.testing.assert_array_equal(store.read("labels/arp/reward"), r * 2)
