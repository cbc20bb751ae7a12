"""The exact CoinRun planner: solves every level, optimally, and feeds `arp collect`."""

from pathlib import Path

import gymnasium
import numpy as np
import yaml

from arp_lightning.cli import main
from arp_lightning.expert import run_episode, success_rate
from arp_lightning.registry import ENVS, EXPERTS
from arp_lightning.store import TrajectoryStore
from arp_lightning_plugins.envs.coinrun import load_variant
from arp_lightning_plugins.envs.coinrun.game import GOAL_REWARD, CoinRunGame
from arp_lightning_plugins.envs.coinrun.levels import ROWS, Level, generate_level
from arp_lightning_plugins.envs.coinrun.physics import State
from arp_lightning_plugins.experts.coinrun import plan

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "tasks" / "coinrun"
NOOP, RIGHT_UP = 4, 8


def _start(level: Level) -> State:
    return State(*level.start, 0, 0)


def _replay(level: Level, actions: list[int]) -> tuple[int, bool]:
    """Steps played and success of ``actions`` on ``level`` in the env's own game."""
    game = CoinRunGame(load_variant("coinrun_test"), 1, 32, 500)
    game.load_level(0, level)
    for t, action in enumerate(actions, 1):
        _, terminated, truncated, success = game.step(np.array([action]), np.ones(1, bool))
        if terminated[0] or truncated[0]:
            return t, bool(success[0])
    return len(actions), False


def test_the_plan_reaches_the_goal_on_many_levels_of_every_variant():
    cases = [(s, "far-right") for s in range(0, 500, 25)]  # train levels
    cases += [(s, "random") for s in range(100000, 100030)]  # test levels (coin or gem)
    for seed, placement in cases:
        level = generate_level(seed, placement)
        path = plan(level, _start(level), 500)
        assert path is not None, (seed, placement)
        actions = [a for a, _ in path]
        assert _replay(level, actions) == (len(actions), True), (seed, placement)


def _flat(goal=(2, 18), enemies=(), chasm=()) -> Level:
    ground = np.full(20, 2, np.int32)
    ground[[0, -1]] = ROWS
    ground[list(chasm)] = 0
    return Level(0, ground, (), tuple(enemies), goal, theme=0)


def test_the_plan_is_the_shortest_and_none_when_there_is_no_way():
    # Running right at one unit per step is the fastest way to the coin of a flat level.
    path = plan(_flat(), _start(_flat()), 500)
    assert len(path) == 72 - 3 - 4 + 1
    # Running straight into this enemy dies at t = 41; the plan jumps it, losing no step ...
    blocked = _flat(enemies=[(10 * 4, 8, 0)])
    actions = [a for a, _ in plan(blocked, _start(blocked), 500)]
    assert len(actions) == 66 and RIGHT_UP in actions
    assert _replay(blocked, actions) == (66, True)
    # ... a four-tile chasm cannot be jumped, and a too-short budget is no plan either.
    chasm = _flat(chasm=range(8, 12))
    assert plan(chasm, _start(chasm), 500) is None
    assert plan(_flat(), _start(_flat()), 65) is None


def test_the_expert_succeeds_through_every_env_and_replans_when_pushed_off():
    expert = EXPERTS.build("coinrun_planner")
    for env_id in ("arp/CoinRun-train-v0", "arp/CoinRun-test-v0", "arp/CoinRunBluegem-test-v0"):
        env = gymnasium.make(env_id)
        for seed in range(2):
            episode = run_episode(expert, env, seed=seed, record_frames=False)
            assert episode.success and episode.rewards[-1] == GOAL_REWARD, (env_id, seed)
        assert success_rate(expert, env, num_episodes=3, seed=10) == 1.0
    env = gymnasium.make("arp/CoinRun-train-v0")
    env.reset(seed=3)
    expert.reset(env)
    expert.act(env)
    for _ in range(5):  # the env leaves the planned path
        env.step(NOOP)
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(expert.act(env))
    assert info["success"] and reward == GOAL_REWARD


def test_the_collect_config_names_registered_parts_at_paper_scale():
    config = yaml.safe_load((CONFIGS / "data.yaml").read_text())
    assert config["splits"]["train"]["episodes"] == 500
    assert config["expert"] in EXPERTS
    envs = [config["env"], *(s["env"] for s in config["splits"].values() if "env" in s)]
    assert all(e in ENVS for e in envs)


def test_cli_collect_writes_a_valid_store_that_replays(tmp_path):
    splits = ("{train: {episodes: 2, seed: 0}, "
              "test_bluegem: {env: arp/CoinRunBluegem-test-v0, episodes: 1, seed: 3}}")
    main(["collect", "--config", str(CONFIGS / "data.yaml"), "--out_dir", str(tmp_path),
          "--splits", splits])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["test_bluegem.h5", "train.h5"]
    train = TrajectoryStore(tmp_path / "train.h5")
    assert train.num_episodes == 2 and train.success.all()
    assert train.env_id == "arp/CoinRun-train-v0" and train.frame_shape == (64, 64, 3)
    assert train.instruction == "The goal is to collect the coin."
    env = gymnasium.make(train.env_id)
    for e in range(train.num_episodes):
        ep = train.episode(e)
        assert ep.env_rewards[-1] == GOAL_REWARD and ep.terminated[-1]
        frames = [env.reset(options={"level": ep.level_seed})[0]]
        frames += [env.step(int(a))[0] for a in ep.actions]
        np.testing.assert_array_equal(np.stack(frames),
                                      np.concatenate([ep.frames, ep.final_frame[None]]))
    gem = TrajectoryStore(tmp_path / "test_bluegem.h5")
    assert gem.instruction == "The goal is to collect the blue gem."
    assert gem.success.all() and min(gem.level_seeds) >= 100000
