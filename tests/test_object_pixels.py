import gymnasium
import numpy as np
import pybullet
import pytest

import arp_lightning  # noqa: F401 (registers the envs)
from arp_lightning import assets
from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.envs.pickup_cup.variant import COLOURS as CUP_COLOURS
from tests.bench_scripts import bench_script

pixels = bench_script("object_pixels")
ObjectPixelsError, input_patch, object_name, object_pixels = (
    pixels.ObjectPixelsError, pixels.input_patch, pixels.object_name, pixels.object_pixels)

LEVEL = 100000


def test_object_names_read_as_text_targets():
    assert object_name("red", "diagonal_line") == "a red diagonal line"
    assert object_name("yellow", "cheese") == "a yellow cheese"


@pytest.mark.parametrize("frame_size", [64, 40])  # 40: 3- and 4-pixel tiles
def test_maze_pixels_show_each_object_in_its_colour_and_the_mouse_hides_one(frame_size):
    env = gymnasium.make("arp/MazeIII-test-v0", frame_size=frame_size)
    frame, _ = env.reset(options={"level": LEVEL})
    found = object_pixels(env)
    assert found == object_pixels(env)  # deterministic, state untouched
    objects = env.unwrapped.level.objects
    assert sorted(o.name for o in found) == sorted(object_name(o.colour, o.shape)
                                                   for o in objects)
    assert [o.name for o in found if o.goal] == ["a red diagonal line"]
    for obj, placed in zip(found, objects, strict=True):
        assert tuple(frame[obj.pixel]) == tuple(assets.colour(placed.colour))
    # the mouse on the goal's tile covers it: the goal is left out
    env.unwrapped._core.position[0] = env.unwrapped.level.goal.position
    assert [o.name for o in object_pixels(env)] == [o.name for o in found if not o.goal]


@pytest.mark.parametrize("env_id, name, frame_size", [
    ("arp/CoinRun-test-v0", "a yellow coin", 64),
    ("arp/CoinRunBluegem-test-v0", "a blue gem", 64),
    ("arp/CoinRun-test-v0", "a yellow coin", 40),  # the drawn window resized to the frame
])
def test_coinrun_goal_pixel_shows_the_goal_once_it_is_in_the_window(env_id, name, frame_size):
    env = gymnasium.make(env_id, frame_size=frame_size)
    expert = EXPERTS.build("coinrun_planner")
    frame, _ = env.reset(options={"level": LEVEL})
    expert.reset(env)
    assert object_pixels(env) == []  # the goal is far right of the start
    goal_colour = tuple(assets.colour(env.unwrapped.variant.goal.colour))
    seen, done = 0, False
    while not done:
        frame, _, terminated, truncated, _ = env.step(expert.act(env))
        done = terminated or truncated
        for obj in object_pixels(env):
            assert (obj.name, obj.goal) == (name, True)
            assert tuple(frame[obj.pixel]) == goal_colour
            seen += 1
    assert seen >= 3


def nearest_cup_colour(rgb: np.ndarray) -> str:
    """The cup colour whose direction in RGB is closest to a (shaded) pixel's."""
    names = [n for n in CUP_COLOURS if n not in ("white", "black")]  # no hue to tell apart
    directions = np.array([CUP_COLOURS[n] for n in names])
    cosines = directions @ rgb / np.linalg.norm(directions, axis=1) / np.linalg.norm(rgb)
    return names[int(np.argmax(cosines))]


def test_pickup_cup_pixels_show_the_cups_and_change_when_a_cup_is_moved_away():
    env = gymnasium.make("arp/PickUpCup-test-v0")
    frame, _ = env.reset(options={"level": LEVEL})
    layout, scene = env.unwrapped.layout, env.unwrapped._scene
    assert layout.distractor.colour not in ("white", "black")  # a level whose cups have hues
    found = {o.goal: o for o in object_pixels(env)}
    assert found[True].name == object_name(layout.target.colour, "cup")
    assert found[False].name == object_name(layout.distractor.colour, "cup")
    for goal, cup in ((True, layout.target), (False, layout.distractor)):
        assert nearest_cup_colour(frame[found[goal].pixel].astype(float)) == cup.colour
    pybullet.resetBasePositionAndOrientation(scene.distractor, (5.0, 5.0, -3.0), (0, 0, 0, 1),
                                             physicsClientId=scene.client)
    moved = scene.render()
    assert tuple(moved[found[False].pixel]) != tuple(frame[found[False].pixel])
    assert tuple(moved[found[True].pixel]) == tuple(frame[found[True].pixel])
    assert [o.goal for o in object_pixels(env)] == [True]
    env.close()


def test_pickup_cup_target_pixel_shows_red_all_along_the_experts_episode():
    env = gymnasium.make("arp/PickUpCup-test-v0")
    expert = EXPERTS.build("pickup_cup_script")
    frame, _ = env.reset(options={"level": LEVEL})
    expert.reset(env)
    shown, done = [], False
    while not done:
        shown += [frame[o.pixel].astype(float) for o in object_pixels(env) if o.goal]
        frame, _, terminated, truncated, _ = env.step(expert.act(env))
        done = terminated or truncated
    assert len(shown) >= 3  # the arm in front of the cup hides its centre, not always
    assert all(nearest_cup_colour(rgb) == "red" for rgb in shown)
    env.close()


def test_input_patch_follows_the_encoders_resize_and_centre_crop():
    assert input_patch((0, 0), (64, 64), (64, 64), (8, 8)) == (0, 0)
    assert input_patch((63, 17), (64, 64), (64, 64), (8, 8)) == (7, 2)
    # 96 x 128: resized to 64 x 85, 10 columns cropped off each side (of the 85)
    assert input_patch((48, 64), (96, 128), (64, 64), (8, 8)) == (4, 4)
    assert input_patch((0, 2), (96, 128), (64, 64), (8, 8)) is None
    assert input_patch((95, 127), (96, 128), (64, 64), (8, 8)) is None
    assert input_patch((95, 110), (96, 128), (64, 64), (8, 8)) == (7, 7)


class Blank(gymnasium.Env):
    observation_space = gymnasium.spaces.Discrete(1)
    action_space = gymnasium.spaces.Discrete(1)


def test_an_env_of_no_known_kind_is_one_line():
    with pytest.raises(ObjectPixelsError, match="cannot locate objects in a Blank; known") as e:
        object_pixels(Blank())
    assert "\n" not in str(e.value)
