"""Extra camera views (the wrist camera of section 4.2) stay beside the front frames: the
DataModules, the fine-tuning transitions and `arp label` read the same front view whether a
store has a wrist view or not, and never the wrist view's pixels."""

import numpy as np
import pytest

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.data.finetune_data import TransitionDataset
from arp_lightning.stages.label import label
from arp_lightning.stages.label_caches import Caches
from arp_lightning.store import TrajectoryStore
from arp_lightning.views import view_frames, view_key
from tests.store_fixtures import write_store

ENCODER = {"name": "mini_clip", "checkpoint": None, "batch_size": 4}


@pytest.fixture
def stores(tmp_path):
    """The same episodes without and with a wrist view (its pixels 255 - the front's)."""
    one, two = tmp_path / "one.h5", tmp_path / "two.h5"
    write_store(one)
    write_store(two, views=("wrist",))
    return one, two


def test_labels_of_a_two_view_store_are_those_of_its_front_frames(stores):
    # the same min and scale
    label([str(p) for p in stores], encoder=ENCODER, caches=Caches(features="clip"))
    one, two = (TrajectoryStore(p) for p in stores)
    assert two.views == ("wrist",)
    for key in ("labels/arp/reward", "labels/arp/return", "features/clip"):
        np.testing.assert_array_equal(one.read(key), two.read(key))


def test_windows_and_transitions_hold_the_front_frames(stores):
    one, two = (TrajectoryWindows(p, None, context_length=3, goal=True) for p in stores)
    for i in range(len(one)):
        a, b = one[i], two[i]
        for key in ("frames", "goal", "actions"):
            np.testing.assert_array_equal(a[key].numpy(), b[key].numpy())
    first, second = (TransitionDataset(TrajectoryStore(p)) for p in stores)
    for i in range(len(first)):
        for key in ("obs", "next", "first"):
            np.testing.assert_array_equal(first[i][key].numpy(), second[i][key].numpy())


def test_view_frames_come_from_info_and_a_missing_one_is_one_line():
    info = {view_key("wrist"): np.ones(3), "level_seed": 0}
    assert view_frames(info, ("wrist",)) == {"wrist": info["wrist_frame"]}
    assert view_frames(info, ()) == {}
    with pytest.raises(ValueError, match="names the view 'side' but its info has no "
                                         "'side_frame'"):
        view_frames(info, ("side",))
