"""The diagnostic oracle reward: the envs' privileged goal distance, its labels (replayed
episodes) and its online rewards (the rollout env's info)."""

import gymnasium
import numpy as np
import pytest
import torch

from arp_lightning.errors import StoreError
from arp_lightning.evaluation.rollout import OnlineReturn, reward_model_from_label, rollout
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from arp_lightning.replay import replayed_info
from arp_lightning.reward import StateRewardModel, build_reward
from arp_lightning.stages.collect import Split, collect
from arp_lightning.stages.label import label
from arp_lightning.stages.reward_map import reward_map
from arp_lightning.store import TrajectoryStore
from arp_lightning_plugins.envs.coinrun import physics
from arp_lightning_plugins.envs.coinrun.levels import Level as CoinRunLevel
from arp_lightning_plugins.envs.maze.level import UNREACHABLE, distances_to, shortest_path

ENCODER = {"name": "mini_clip", "checkpoint": None, "batch_size": 8}


def test_maze_distances_on_a_hand_built_maze():
    walls = np.array([[0, 0, 0],
                      [1, 1, 0],
                      [0, 0, 0]], bool)
    distance = distances_to(walls, (2, 0))
    assert distance.tolist() == [[6, 5, 4],
                                 [UNREACHABLE, UNREACHABLE, 3],
                                 [0, 1, 2]]


def test_maze_env_reports_the_bfs_path_length_to_the_goal():
    env = gymnasium.make("arp/MazeIII-test-v0")
    _, info = env.reset(seed=3)
    level, start = env.unwrapped.level, env.unwrapped.agent_position
    path = shortest_path(level.walls, start, level.goal.position)
    assert info["goal_distance"] == len(path) - 1
    for cell in path[1:]:  # walk the shortest path: one tile closer every step
        move = np.subtract(cell, env.unwrapped.agent_position)
        action = {(0, -1): 1, (1, 0): 3, (-1, 0): 5, (0, 1): 7}[tuple(move)]
        _, _, terminated, _, step_info = env.step(action)
        assert step_info["goal_distance"] == info["goal_distance"] - 1
        info = step_info
    assert terminated and info["success"] and info["goal_distance"] == 0


def test_coinrun_distance_on_a_hand_built_level():
    ground = np.array([12, *([2] * 8), 12])  # walls at both ends, flat ground 2 tiles high
    level = CoinRunLevel(seed=0, ground=ground, saws=(), enemies=(), goal=(2, 6), theme=0)
    env = gymnasium.make("arp/CoinRun-train-v0").unwrapped
    env.reset(seed=0)
    core = env._core
    core.load_level(0, level)
    x, y = int(core.state.x[0]), int(core.state.y[0])
    # centres: the runner's box (x + 1.5, y + 2), the goal tile (6.5, 2.5) tiles * TILE
    expected = (abs(6.5 * physics.TILE - (x + 1.5)) + abs(2.5 * physics.TILE - (y + 2))) \
        / physics.TILE
    assert core.goal_distance()[0] == pytest.approx(expected)
    core.step(np.array([7]), np.ones(1, bool))  # RIGHT: one unit nearer
    assert core.goal_distance()[0] == pytest.approx(expected - 1 / physics.TILE)


def test_vector_envs_report_goal_distance_at_reset_and_every_step():
    for env_id in ("arp/MazeI-train-v0", "arp/CoinRun-train-v0"):
        envs = gymnasium.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
        _, info = envs.reset(seed=0)
        assert info["goal_distance"].shape == (3,) and (info["goal_distance"] > 0).all()
        _, _, _, _, info = envs.step(np.full(3, 4))
        assert info["goal_distance"].dtype == np.float32
        envs.close()


@pytest.fixture(scope="module")
def maze_store(tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle")
    collect(env="arp/MazeI-train-v0", expert="maze_bfs", out_dir=str(out),
            splits={"train": Split(episodes=4, seed=0)})
    return out / "train.h5"


def test_oracle_labels_replay_the_episodes(maze_store):
    label([str(maze_store)], name="oracle", encoder=ENCODER, reward={"name": "oracle"})
    store = TrajectoryStore(maze_store)
    rewards = store.read("labels/oracle/reward")
    for e, length in enumerate(store.lengths):
        # the planner is one tile nearer every step and touches the goal after the last one
        np.testing.assert_array_equal(rewards[store.episode_slice(e)],
                                      -np.arange(length, 0, -1, dtype=np.float32))
    attrs = store.label_attrs("oracle")
    assert attrs["reward_offset"] == rewards.min()
    assert "privileged" in attrs["diagnostic"]
    assert store.read("labels/oracle/return")[0] > 0


def test_a_replay_that_diverges_is_one_line_naming_the_store(maze_store, monkeypatch):
    store = TrajectoryStore(maze_store)
    monkeypatch.setattr(store, "env_id", "arp/MazeII-train-v0")  # other objects, other frames
    with pytest.raises(StoreError, match=r"train\.h5: episode 0 .* replays to another frame"):
        replayed_info(store, "goal_distance")


def test_online_oracle_rewards_come_from_the_rollout_env():
    attrs = {"reward": '{"name": "oracle"}', "reward_offset": -20.0, "return_scale": 10.0}
    model = reward_model_from_label(attrs)
    assert isinstance(model, StateRewardModel)
    torch.manual_seed(0)
    policy = ARPDecisionTransformer(
        obs_encoder={"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2},
        transformer={"width": 16, "heads": 2}, sample_actions=False,
    ).eval()
    online = OnlineReturn(model, attrs, 1.0)
    records = rollout(policy, "arp/MazeI-test-v0", [100003, 100004], online, record=2,
                      env_kwargs={"max_episode_steps": 6}, keep_info=["goal_distance"])
    for r in records:
        distances = np.array(r.info["goal_distance"][:-1])  # of the frames acted on
        np.testing.assert_array_equal(r.rewards, -distances)
        # R_{t+1} = R_t - (r_t - m) / scale with the oracle's r_t
        expected = 1.0 - np.cumsum((-distances[:-1] + 20.0) / 10.0)
        assert np.allclose(r.returns[1:], expected, atol=1e-5)


def test_the_oracle_is_no_frame_reward():
    with pytest.raises(ValueError, match="reads the env's state"):
        reward_map(["arp/MazeI-test-v0"], levels=1, reward={"name": "oracle"})
    assert build_reward({"name": "oracle"}).diagnostic


def test_pick_up_cup_episodes_replay_to_the_gripper_to_cup_distance(tmp_path):
    collect(env="arp/PickUpCup-train-v0", expert="pickup_cup_script", out_dir=str(tmp_path),
            splits={"train": Split(episodes=2, seed=0)})
    store = TrajectoryStore(tmp_path / "train.h5")
    distances = replayed_info(store, "goal_distance")
    env = gymnasium.make("arp/PickUpCup-train-v0")
    _, info = env.reset(options={"level": int(store.level_seeds[0])})
    target = env.unwrapped.target_cup_position
    assert distances[0] == pytest.approx(np.linalg.norm(info["gripper_position"] - target),
                                         abs=1e-6)
    assert distances[store.episode_slice(0)].min() < 0.01  # the script grasps the cup
    env.close()
