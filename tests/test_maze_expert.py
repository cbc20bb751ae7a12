"""The exact maze expert and the success-rate measurement."""

import gymnasium
import numpy as np
import pytest

from arp_lightning.expert import Expert, run_episode, success_rate
from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.envs.maze import MazeEnv
from arp_lightning_plugins.envs.maze.level import shortest_path
from arp_lightning_plugins.experts.maze import MazeBFSExpert

MAZE_IDS = ["arp/MazeI-train-v0", "arp/MazeI-test-v0", "arp/MazeII-train-v0",
            "arp/MazeII-test-v0", "arp/MazeIII-test-v0"]


def test_expert_is_registered():
    assert isinstance(EXPERTS.build("maze_bfs"), MazeBFSExpert)


@pytest.mark.parametrize("env_id", MAZE_IDS)
def test_expert_succeeds_on_every_level(env_id):
    env = gymnasium.make(env_id)
    assert success_rate(EXPERTS.build("maze_bfs"), env, num_episodes=300, seed=0) == 1.0


def test_expert_takes_the_shortest_path_and_touches_nothing_else():
    env = MazeEnv("maze_iii_test")
    expert = MazeBFSExpert()
    for seed in range(20):
        episode = run_episode(expert, env, seed=seed)
        assert episode.success and episode.terminated and not episode.truncated
        assert episode.rewards.tolist() == [0.0] * (len(episode.rewards) - 1) + [10.0]
        # A perfect maze has one path between two cells, and other objects stay off it.
        level = env.level
        path = shortest_path(level.walls, level.start, level.goal.position)
        assert len(episode.actions) == len(path) - 1
        assert not {o.position for o in level.objects if not o.goal} & set(path)


def test_success_rate_of_other_policies():
    env = MazeEnv("maze_i_train", max_episode_steps=30)
    rng = np.random.default_rng(0)
    random_rate = success_rate(lambda obs: int(rng.integers(15)), env, num_episodes=30)
    assert 0.0 <= random_rate < 0.5

    class StandStill(Expert):
        def act(self, env):
            return 4

    assert success_rate(StandStill(), env, num_episodes=5) == 0.0
    with pytest.raises(ValueError, match="num_episodes"):
        success_rate(StandStill(), env, num_episodes=0)


def test_epsilon_greedy_plays_its_expert_and_random_moves_that_replay_per_level():
    from arp_lightning_plugins.experts.epsilon_greedy import EpsilonGreedyExpert

    env = gymnasium.make("arp/MazeI-train-v0")

    def actions(expert, level):
        return run_episode(expert, env, options={"level": level}, record_frames=False)

    noisy = {"name": "epsilon_greedy", "expert": "maze_bfs", "epsilon": 0.3}
    for level in range(5):
        clean = actions(EXPERTS.build("maze_bfs"), level)
        # epsilon 0 is the expert itself
        assert np.array_equal(actions(EXPERTS.build({**noisy, "epsilon": 0.0}), level).actions,
                              clean.actions)
        first, again = actions(EXPERTS.build(noisy), level), actions(EXPERTS.build(noisy), level)
        assert np.array_equal(first.actions, again.actions)  # a level's demo replays
        assert first.success and len(first.actions) > len(clean.actions)  # it plans on
    # epsilon 1: every action uniform over the 15, whatever the expert says
    uniform = EpsilonGreedyExpert("maze_bfs", epsilon=1.0)
    drawn = np.concatenate([actions(uniform, level).actions for level in range(3)])
    assert set(drawn.tolist()) == set(range(15))
    assert EXPERTS.build(noisy).drives == MazeBFSExpert.drives
    with pytest.raises(ValueError, match=r"epsilon_greedy: epsilon must be in \[0, 1\], got 1.5"):
        EpsilonGreedyExpert("maze_bfs", epsilon=1.5)
