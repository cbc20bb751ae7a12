"""Conventions every registered game env follows: Gymnasium conformance and seeded levels."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import arp_lightning
from tests.rollouts import play

PAPER_IDS = ["arp/MazeI-train-v0", "arp/MazeI-test-v0", "arp/MazeII-train-v0",
             "arp/MazeII-test-v0", "arp/MazeIII-test-v0", "arp/CoinRun-train-v0",
             "arp/CoinRun-test-v0", "arp/CoinRunBluegem-test-v0"]


@pytest.mark.parametrize("env_id", PAPER_IDS)
def test_paper_id_is_registered_and_passes_check_env(env_id):
    assert env_id in arp_lightning.ENVS.names()
    env = gymnasium.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.spec.max_episode_steps == 500
    assert env.action_space == gymnasium.spaces.Discrete(15)
    assert env.observation_space.shape == (64, 64, 3)


@pytest.mark.parametrize("env_id", ["arp/MazeIII-test-v0", "arp/CoinRun-test-v0"])
def test_reset_with_a_seed_is_deterministic_and_seeds_differ(env_id):
    env = gymnasium.make(env_id).unwrapped
    actions = np.random.default_rng(0).integers(0, 15, 40)

    (a, level_a), (b, level_b), (c, level_c) = (play(env, s, actions) for s in (3, 3, 4))
    np.testing.assert_array_equal(a, b)
    assert level_a == level_b != level_c
    assert not np.array_equal(a[0], c[0])
