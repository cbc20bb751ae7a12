"""The CoinRun envs: Gymnasium conformance, levels and goals, hazards, the batched fast path."""

import gymnasium
import numpy as np
import pytest

from arp_lightning_plugins.envs.coinrun import (
    CoinRunEnv,
    CoinRunVectorEnv,
    load_variant,
    register_variant,
)
from arp_lightning_plugins.envs.coinrun.game import GOAL_REWARD, CoinRunGame
from arp_lightning_plugins.envs.coinrun.levels import ROWS, Level, generate_level
from arp_lightning_plugins.envs.coinrun.physics import TILE
from arp_lightning_plugins.envs.maze.variant import VariantError

COINRUN_IDS = ["arp/CoinRun-train-v0", "arp/CoinRun-test-v0", "arp/CoinRunBluegem-test-v0"]
RIGHT, RIGHT_UP, NOOP = 7, 8, 4


def test_instructions_follow_the_paper():
    assert gymnasium.make(COINRUN_IDS[2]).unwrapped.instruction == (
        "The goal is to collect the blue gem.")
    assert gymnasium.make(COINRUN_IDS[1]).unwrapped.instruction == (
        "The goal is to collect the coin.")


def test_levels_follow_procgen_ranges_and_fix_layout_across_variants():
    train = CoinRunEnv("coinrun_train")
    seeds = {train.reset(seed=s)[1]["level_seed"] for s in range(30)}
    assert all(0 <= s < 500 for s in seeds) and len(seeds) > 20
    test = CoinRunEnv("coinrun_test")
    assert all(test.reset(seed=s)[1]["level_seed"] >= 100000 for s in range(10))
    # A level seed fixes the layout in every variant; only the goal moves.
    a, b = generate_level(123, "far-right"), generate_level(123, "random")
    np.testing.assert_array_equal(a.ground, b.ground)
    assert (a.saws, a.enemies, a.theme) == (b.saws, b.enemies, b.theme)


def test_coin_far_right_on_every_train_level_and_elsewhere_on_most_test_levels():
    for seed in range(500):
        level = generate_level(seed, "far-right")
        assert level.goal == (level.ground[-2], level.cols - 2)
    far = [generate_level(seed, "random") for seed in range(100000, 100200)]
    elsewhere = np.mean([lv.goal[1] != lv.cols - 2 for lv in far])
    assert elsewhere > 0.9
    for lv in far:  # on the ground or one tile above it, never over a chasm or a hazard
        row, col = lv.goal
        assert lv.ground[col] > 0 and row - lv.ground[col] in (0, 1)
        assert (row, col) not in lv.saws and 2 < col < lv.cols - 1


def test_frames_show_the_goal_object_of_the_variant():
    level = _flat_level(goal=(2, 4))
    for name, rgb in (("coinrun_test", (250, 215, 30)), ("coinrun_bluegem_test", (40, 90, 235))):
        game = CoinRunGame(load_variant(name), 1, 64, 500)
        game.load_level(0, level)
        frame = game.render()[0].astype(int)
        assert (np.abs(frame - rgb).sum(-1) < 30).sum() > 10, name


@pytest.mark.parametrize("frame_size", [32, 100, 256])
def test_frame_size_is_configurable(frame_size):
    env = CoinRunEnv("coinrun_train", frame_size=frame_size)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (frame_size, frame_size, 3) and obs.dtype == np.uint8
    assert env.step(RIGHT)[0].shape == obs.shape


def test_themes_vary_across_levels():
    env = CoinRunEnv("coinrun_train")
    corners = {tuple(env.reset(options={"level": s})[0][0, -1]) for s in range(8)}
    assert len(corners) > 4


def _flat_level(cols=20, goal=(2, 18), saws=(), enemies=(), chasm=None) -> Level:
    """A hand-made level: flat ground two tiles high, walls at both ends."""
    ground = np.full(cols, 2, np.int32)
    ground[[0, -1]] = ROWS
    if chasm is not None:
        ground[chasm] = 0
    return Level(0, ground, tuple(saws), tuple(enemies), goal, theme=0)


def _run(level: Level, actions, variant="coinrun_train"):
    """Play scripted actions on a hand-made level; (step it ended at, reward, success)."""
    game = CoinRunGame(load_variant(variant), 1, 64, 500)
    game.load_level(0, level)
    for t, action in enumerate(actions, 1):
        reward, terminated, truncated, success = game.step(np.array([action]), np.ones(1, bool))
        if terminated[0] or truncated[0]:
            return t, float(reward[0]), bool(success[0]), game
    return None, 0.0, False, game


def test_running_right_reaches_the_far_right_coin_on_a_flat_level():
    # The agent (3 units wide) starts at x = 4; the coin's tile starts at x = 72.
    t, reward, success, _ = _run(_flat_level(), [RIGHT] * 100)
    assert (t, reward, success) == (72 - 3 - 4 + 1, GOAL_REWARD, True)


def test_hazards_end_episodes_without_reward():
    # Each hazard alone on the flat level: running right dies on it and never gets the coin.
    saw = _flat_level(saws=[(2, 8)])
    t, reward, success, _ = _run(saw, [RIGHT] * 100)
    assert (t, reward, success) == (8 * TILE - 3 - 4 + 1, 0.0, False)

    t, reward, success, game = _run(_flat_level(chasm=8), [RIGHT] * 100)
    assert t is not None and (reward, success) == (0.0, False)
    assert game.state.y[0] < 0 and 7 * TILE < game.state.x[0] < 9 * TILE

    enemy = _flat_level(enemies=[(10 * TILE, 2 * TILE, 0)])
    t, reward, success, _ = _run(enemy, [RIGHT] * 100)
    # It paces right as fast as the agent runs, turns at x = 48 (t = 40) and meets it.
    assert (t, reward, success) == (41, 0.0, False)

    # Jumping over the saw and the chasm at the right time gets past them.
    hop = [RIGHT] * 23 + [RIGHT_UP] + [RIGHT] * 100
    assert _run(saw, hop)[2] and _run(_flat_level(chasm=8), hop)[2]


def test_the_far_right_wall_ends_the_episode_without_the_goal():
    # The test variant's coin one tile up over column 10: running along the ground misses it.
    level = _flat_level(goal=(3, 10))
    t, reward, success, _ = _run(level, [RIGHT] * 100, "coinrun_test")
    assert (t, reward, success) == (19 * TILE - 3 - 4, 0.0, False)
    assert _run(level, [RIGHT] * 29 + [RIGHT_UP] + [RIGHT] * 100, "coinrun_test")[2]


def test_episodes_truncate_at_the_step_limit():
    env = gymnasium.make("arp/CoinRun-train-v0")
    env.reset(seed=0)
    for _ in range(499):
        assert env.step(NOOP)[2:4] == (False, False)
    assert env.step(NOOP)[2:4] == (False, True)


def test_vector_env_equals_single_envs_step_for_step():
    kwargs = {"max_episode_steps": 40}
    vec = gymnasium.make_vec("arp/CoinRun-test-v0", num_envs=4,
                             vectorization_mode="vector_entry_point", **kwargs)
    assert isinstance(vec, CoinRunVectorEnv)
    ref = gymnasium.make_vec("arp/CoinRun-test-v0", num_envs=4, vectorization_mode="sync",
                             **kwargs)
    a_obs, a_info = vec.reset(seed=5)
    b_obs, b_info = ref.reset(seed=5)
    np.testing.assert_array_equal(a_obs, b_obs)
    np.testing.assert_array_equal(a_info["level_seed"], b_info["level_seed"])
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        actions = rng.choice([RIGHT, RIGHT_UP, NOOP, 1, 5], 4)
        a, b = vec.step(actions), ref.step(actions)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        if "success" in b[4]:  # sync envs report it only for sub-envs that stepped
            reported = b[4]["_success"]
            np.testing.assert_array_equal(a[4]["success"][reported], b[4]["success"][reported])
        ends += int((a[2] | a[3]).sum())
    assert ends >= 8  # autoresets were exercised


def test_a_user_variant_file_registers_and_bad_files_give_one_clear_error(tmp_path):
    path = tmp_path / "red_star.yaml"
    path.write_text("id: arp/TestRedStarRun-v0\ninstruction: The goal is to collect the red "
                    "star.\ngoal: {shape: star, colour: red, place: random}\nstart_level: 3\n"
                    "num_levels: 2\nmax_episode_steps: 60\n")
    env_id = register_variant(path)
    env = gymnasium.make(env_id)
    assert env.reset(seed=0)[1]["level_seed"] in (3, 4) and env.spec.max_episode_steps == 60
    bad = {
        "shape": ("goal: {shape: blob, colour: red, place: random}", "unknown shape 'blob'"),
        "colour": ("goal: {shape: coin, colour: mauve, place: random}", "unknown colour 'mauve'"),
        "place": ("goal: {shape: coin, colour: red, place: top}", "goal.place: unknown value"),
        "field": ("goal: {shape: coin, colour: red, place: random}\nlevels: 3",
                  "unknown field 'levels'"),
        "goal": ("start_level: 0", "missing field 'goal'"),
    }
    for name, (body, message) in bad.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(f"instruction: Collect it.\n{body}\n")
        with pytest.raises(VariantError, match=message):
            load_variant(path)
    with pytest.raises(VariantError, match="unknown coinrun variant 'coinrun_nope'"):
        CoinRunEnv("coinrun_nope")
    with pytest.raises(VariantError, match="frame_size must be an integer in"):
        CoinRunEnv(frame_size=1000)
