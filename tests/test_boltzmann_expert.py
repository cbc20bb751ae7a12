"""The Boltzmann maze expert: the planner at temperature 0, detours that last and recover."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml

from arp_lightning.expert import check_drives, run_episode
from arp_lightning.registry import EXPERTS
from arp_lightning.stages.collect import Split, collect, expert_record
from arp_lightning.store import TrajectoryStore
from arp_lightning_plugins.envs.maze.game import MOVES
from arp_lightning_plugins.experts import boltzmann
from arp_lightning_plugins.experts.boltzmann import (
    MOVE_ACTIONS,
    BoltzmannExpert,
    distance_field,
    move_probabilities,
    successor_distances,
)
from arp_lightning_plugins.experts.maze import MazeBFSExpert

CONFIG = Path(__file__).resolve().parents[1] / "configs/tasks/maze_i/data_boltzmann.yaml"
LEVELS = range(20)


def _episodes(expert, env_id, levels=LEVELS):
    env = gymnasium.make(env_id)
    return [run_episode(expert, env, options={"level": level}, record_frames=False)
            for level in levels]


def test_registered_for_mazes_and_records_no_intended_actions():
    expert = EXPERTS.build({"name": "boltzmann", "temperature": 1.0})
    assert isinstance(expert, BoltzmannExpert) and expert.temperature == 1.0
    assert expert.drives == MazeBFSExpert.drives
    assert expert_record(expert) == {"intended_actions": False}
    with pytest.raises(ValueError, match="BoltzmannExpert drives MazeEnv envs"):
        check_drives(expert, "arp/CoinRun-train-v0")


@pytest.mark.parametrize("env_id", ["arp/MazeI-train-v0", "arp/MazeIII-test-v0"])
def test_temperature_zero_is_the_planner_action_for_action(env_id):
    levels = [*range(5), 100000, 100001, 100002] if "test" in env_id else range(8)
    planner = _episodes(MazeBFSExpert(), env_id, levels)
    # persistence only ever continues a detour, and at temperature 0 none starts
    for persistence in (0.0, 0.9):
        cold = _episodes(BoltzmannExpert(temperature=0, persistence=persistence), env_id, levels)
        for ours, theirs in zip(cold, planner, strict=True):
            np.testing.assert_array_equal(ours.actions, theirs.actions)
            assert ours.success


def test_defaults_take_longer_detours_and_still_succeed():
    planner = _episodes(MazeBFSExpert(), "arp/MazeI-train-v0")
    one_step = _episodes(BoltzmannExpert(persistence=0.0), "arp/MazeI-train-v0")
    default = _episodes(BoltzmannExpert(), "arp/MazeI-train-v0")
    lengths = {name: np.mean([len(e.actions) for e in episodes])
               for name, episodes in [("planner", planner), ("one_step", one_step),
                                      ("default", default)]}
    assert lengths["default"] > 1.5 * lengths["planner"]
    assert lengths["default"] > lengths["one_step"]  # persistence makes the detours last
    assert np.mean([e.success for e in default]) >= 0.9
    # only moves: no Procgen no-op action is ever played
    assert set(np.concatenate([e.actions for e in default]).tolist()) <= set(MOVE_ACTIONS)


def test_recovers_at_a_high_temperature():
    hot = _episodes(BoltzmannExpert(temperature=5.0), "arp/MazeI-train-v0", range(10))
    assert np.mean([e.success for e in hot]) >= 0.9


def test_a_level_replays_and_the_distances_are_searched_once_an_episode(monkeypatch):
    searches = []

    def counted(level):
        searches.append(level.seed)
        return distance_field(level)

    monkeypatch.setattr(boltzmann, "distance_field", counted)
    first = _episodes(BoltzmannExpert(), "arp/MazeI-train-v0", range(4))
    assert searches == [0, 1, 2, 3]
    again = _episodes(BoltzmannExpert(), "arp/MazeI-train-v0", range(4))
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.actions, b.actions)
    other = _episodes(BoltzmannExpert(), "arp/MazeI-train-v0", [0, 0])
    np.testing.assert_array_equal(other[0].actions, other[1].actions)


def test_moves_onto_objects_that_are_not_the_goal_have_probability_zero():
    env = gymnasium.make("arp/MazeIII-test-v0")
    checked = 0
    for level in range(100000, 100010):
        env.reset(options={"level": level})
        maze = env.unwrapped.level
        distance = distance_field(maze)
        assert distance[maze.goal.position] == 0
        for obj in (o for o in maze.objects if not o.goal):
            assert distance[obj.position] == np.inf
            for step in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                here = (obj.position[0] + step[0], obj.position[1] + step[1])
                if not (0 <= min(here) and max(here) < maze.size) or maze.walls[here]:
                    continue
                if distance[here] == np.inf:
                    continue  # behind the object: the mouse never gets there
                after = successor_distances(distance, maze.walls, here)
                onto = [tuple(m) for m in MOVES[MOVE_ACTIONS]].index((-step[0], -step[1]))
                assert after[onto] == np.inf
                assert move_probabilities(after, 1e6)[onto] == 0
                checked += 1
    assert checked > 5
    # hot enough that detours start from nearly uniform moves: none touches a distractor
    hot = _episodes(BoltzmannExpert(temperature=100.0), "arp/MazeIII-test-v0",
                    range(100000, 100005))
    assert all(e.success for e in hot if e.terminated)


@pytest.mark.parametrize("kwargs, message", [
    ({"temperature": -1}, "boltzmann: temperature must be >= 0 and finite, got -1"),
    ({"temperature": float("inf")}, "boltzmann: temperature must be >= 0 and finite, got inf"),
    ({"persistence": 1.5}, r"boltzmann: persistence must be in \[0, 1\], got 1.5"),
    ({"persistence": -0.1}, r"boltzmann: persistence must be in \[0, 1\], got -0.1"),
])
def test_bad_settings_are_one_line_errors_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        EXPERTS.build({"name": "boltzmann", **kwargs})


def test_collect_with_the_shipped_config(tmp_path):
    config = yaml.safe_load(CONFIG.read_text())
    collect(env=config["env"], expert=config["expert"], out_dir=str(tmp_path),
            splits={"train": Split(episodes=3, seed=0)}, env_kwargs={"frame_size": 32})
    store = TrajectoryStore(tmp_path / "train.h5")
    assert store.num_episodes == 3 and store.success.all()
    assert store.provenance["expert"] == {"name": "boltzmann", "temperature": 0.7,
                                          "persistence": 0.9}
