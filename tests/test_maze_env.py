"""The maze envs: Gymnasium conformance, levels, variants as data, the batched fast path."""

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from arp_lightning import assets
from arp_lightning_plugins.envs.maze import (
    MazeEnv,
    MazeVectorEnv,
    VariantError,
    load_variant,
    register_variant,
)
from arp_lightning_plugins.envs.maze.game import DOWN, LEFT, NOOP, RIGHT, UP

USER_VARIANT = """
id: arp/TestStarMaze-v0
instruction: Navigate a maze to collect the blue star.
objects:
  - {shape: star, colour: blue, place: bottom-right, goal: true}
  - {shape: key, colour: green, place: random}
start: top-left
maze_size: [7, 9]
start_level: 7
num_levels: 3
max_episode_steps: 40
"""


def test_make_works_from_a_bare_python():
    code = ("import gymnasium; env = gymnasium.make('arp_lightning:arp/MazeI-train-v0'); "
            "obs, _ = env.reset(seed=0); print(obs.shape, obs.dtype)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(64, 64, 3) uint8"


def test_make_vec_returns_the_batched_env():
    vec = gymnasium.make_vec("arp/MazeII-test-v0", num_envs=4,
                             vectorization_mode="vector_entry_point")
    assert isinstance(vec, MazeVectorEnv)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (4, 64, 64, 3) and obs.dtype == np.uint8
    assert vec.unwrapped.variant.max_episode_steps == 500


def test_level_seed_fixes_layout_objects_and_theme():
    env = MazeEnv("maze_ii_test")
    first, _ = env.reset(seed=1, options={"level": 123456})
    level = env.level
    again, info = env.reset(seed=99, options={"level": 123456})
    np.testing.assert_array_equal(first, again)
    assert info["level_seed"] == 123456
    assert env.level.theme == level.theme and env.level.objects == level.objects


def test_train_and_test_levels_are_disjoint():
    train, test = MazeEnv("maze_i_train"), MazeEnv("maze_i_test")
    train_seeds = {train.reset(seed=s)[1]["level_seed"] for s in range(200)}
    test_seeds = {test.reset(seed=s)[1]["level_seed"] for s in range(200)}
    assert all(0 <= s < 500 for s in train_seeds) and len(train_seeds) > 100
    assert not train_seeds & test_seeds and min(test_seeds) >= 500


def _is_top_right(env):
    return env.level.goal.position == (0, env.level.size - 1)


def _yellow_pixels_top_right(frame, env):
    tile = 64 // env.level.size
    margin = (64 - tile * env.level.size) // 2
    patch = frame[margin : margin + tile, 64 - margin - tile : 64 - margin]
    return np.all(np.abs(patch.astype(int) - assets.colour("yellow")) < 30, axis=-1).sum()


def test_maze_i_cheese_is_top_right_in_training_only():
    train, test = MazeEnv("maze_i_train"), MazeEnv("maze_i_test")
    for seed in range(50):
        frame, _ = train.reset(seed=seed)
        assert _is_top_right(train) and train.level.goal.shape == "cheese"
        assert _yellow_pixels_top_right(frame, train) >= 3
    corner = [test.reset(seed=s) and _is_top_right(test) for s in range(50)]
    assert sum(corner) < 10


def test_actions_follow_procgen_and_walls_block():
    env = MazeEnv("maze_i_train")
    env.reset(seed=0)
    start = env.agent_position
    for action in (0, 2, 4, 6, 8, *range(9, 15)):
        env.step(action)
        assert env.agent_position == start
    deltas = {LEFT: (0, -1), DOWN: (1, 0), UP: (-1, 0), RIGHT: (0, 1)}
    walls = env.level.walls
    for action, (dr, dc) in deltas.items():
        env.reset(seed=0)
        r, c = start[0] + dr, start[1] + dc
        inside = 0 <= r < walls.shape[0] and 0 <= c < walls.shape[1]
        env.step(action)
        assert env.agent_position == ((r, c) if inside and not walls[r, c] else start)
    assert NOOP == 4


def test_a_user_variant_file_registers_and_runs(tmp_path):
    path = tmp_path / "star.yaml"
    path.write_text(USER_VARIANT)
    env_id = register_variant(path)
    assert env_id == "arp/TestStarMaze-v0" and register_variant(path) == env_id
    env = gymnasium.make(env_id)
    check_env(env.unwrapped)
    _, info = env.reset(seed=0)
    level = env.unwrapped.level
    assert 7 <= info["level_seed"] < 10 and level.size in (7, 9)
    assert level.start == (0, 0) and level.goal.position == (level.size - 1, level.size - 1)
    assert [o.shape for o in level.objects] == ["star", "key"]
    vec = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert vec.reset(seed=0)[0].shape == (2, 64, 64, 3)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("shape: star", "shape: blob"), "objects[0].shape: unknown shape 'blob'"),
        (("colour: green", "colour: mauve"), "objects[1].colour: unknown colour 'mauve'"),
        ((", goal: true", ""), "exactly one object must have goal: true, found 0"),
        (("place: random}", "place: random, goal: true}"), "found 2"),
        (("maze_size: [7, 9]", "maze_size: [6, 9]"), "maze_size must be"),
        (("start: top-left", "start: bottom-right"), "two things are placed at the bottom-right"),
        (("start_level: 7", "start_lvl: 7"), "unknown field 'start_lvl'"),
    ],
)
def test_bad_variant_files_give_one_clear_error(tmp_path, edit, message):
    path = tmp_path / "bad.yaml"
    path.write_text(USER_VARIANT.replace(*edit))
    with pytest.raises(VariantError) as err:
        load_variant(path)
    assert message in str(err.value) and str(path) in str(err.value)
    assert "\n" not in str(err.value)


def test_unknown_variant_name_and_bad_frame_size():
    with pytest.raises(VariantError, match="unknown maze variant 'maze_iv'"):
        MazeEnv("maze_iv")
    with pytest.raises(VariantError, match="frame_size"):
        MazeEnv(frame_size=8)


def test_frame_size_is_configurable_up_to_256():
    env = MazeEnv("maze_i_train", frame_size=256)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (256, 256, 3) and env.observation_space.contains(obs)


def test_vector_env_equals_single_envs_step_for_step():
    n, steps = 6, 120
    vec = MazeVectorEnv(n, "maze_iii_test", max_episode_steps=25)
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: MazeEnv("maze_iii_test", max_episode_steps=25) for _ in range(n)]
    )
    obs_v, info_v = vec.reset(seed=5)
    obs_s, info_s = sync.reset(seed=5)
    np.testing.assert_array_equal(obs_v, obs_s)
    np.testing.assert_array_equal(info_v["level_seed"], info_s["level_seed"])
    rng = np.random.default_rng(1)
    touched = truncated = 0
    for _ in range(steps):
        # Mostly moves, so episodes end by touching objects as well as by truncation.
        actions = rng.choice([LEFT, DOWN, UP, RIGHT, NOOP], n)
        out_v, out_s = vec.step(actions), sync.step(actions)
        for a, b in zip(out_v[:4], out_s[:4], strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(out_v[4]["level_seed"], out_s[4]["level_seed"])
        touched += int(out_v[2].sum())
        truncated += int(out_v[3].sum())
    assert touched > 0 and truncated > 0
