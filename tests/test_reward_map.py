import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml

import arp_lightning  # noqa: F401 (registers the envs)
from arp_lightning.cli import main
from arp_lightning.placement import AgentPlacements, path_distances
from arp_lightning.stages.reward_map import (
    distance_spearman,
    goal_distances,
    goal_vs_distractor_auc,
    heat_grid,
    reward_auc,
    reward_map,
    training_place_distances,
)

# A hand-built level: a U-shaped corridor, goal at the end of the right arm, one distractor.
#   row 0:  G . #  . D
#   row 1:  . . #  . .
#   row 2:  . . .  . .
WALLS = np.array([[0, 0, 1, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 0, 0]], bool)


def hand_built() -> AgentPlacements:
    walkable = ~WALLS
    walkable[0, 0] = walkable[0, 4] = False
    cells = np.argwhere(walkable)
    return AgentPlacements(cells, np.zeros((len(cells), 8, 8, 3), np.uint8), walkable,
                           (0, 0), ((0, 4),))


def test_distances_follow_the_corridor_not_the_straight_line():
    p = hand_built()
    dist = dict(zip(map(tuple, p.cells), goal_distances(p), strict=True))
    assert dist[(0, 1)] == 1 and dist[(2, 2)] == 4
    assert dist[(0, 3)] == 7  # two columns away in a straight line, seven along the corridor
    free = np.ones((3, 3), bool)
    free[1, 1] = False
    assert path_distances(free, (0, 0))[2, 2] == 4


def test_a_reward_of_minus_the_distance_has_spearman_one_and_auc_one():
    p = hand_built()
    d = goal_distances(p)
    assert distance_spearman(-d.astype(float), d) == pytest.approx(1.0)
    assert distance_spearman(d.astype(float), d) == pytest.approx(-1.0)
    assert np.isnan(distance_spearman(np.ones(len(d)), d))
    assert goal_vs_distractor_auc(-d.astype(float), p) == pytest.approx(1.0)
    assert goal_vs_distractor_auc(d.astype(float), p) == pytest.approx(0.0)
    cosine_scale = 70.0 - 0.01 * d  # rewards of 100 * cos: large, close together
    assert goal_vs_distractor_auc(cosine_scale, p) == pytest.approx(1.0)
    no_distractor = AgentPlacements(p.cells, p.frames, p.walkable, p.goal, ())
    assert np.isnan(goal_vs_distractor_auc(-d.astype(float), no_distractor))
    grid = heat_grid(p, -d.astype(float))
    assert grid[0, 1] == -1 and np.isnan(grid[0, 2]) and np.isnan(grid[0, 0])


def test_the_training_place_spearman_tells_a_reward_that_learnt_the_place():
    p = hand_built()
    assert training_place_distances(p) is None
    place = np.zeros_like(WALLS)
    place[0, 3:] = True  # the top-right corner, the distractor's tile among it
    corner = AgentPlacements(p.cells, p.frames, p.walkable, p.goal, p.distractors, place)
    to_place = training_place_distances(corner)
    dist = dict(zip(map(tuple, p.cells), to_place, strict=True))
    assert dist[(0, 3)] == 1 and dist[(1, 4)] == 2 and dist[(0, 1)] == 7  # 6 steps + 1
    assert distance_spearman(-to_place.astype(float), to_place) == pytest.approx(1.0)
    env = gymnasium.make("arp/MazeI-test-v0")
    env.reset(options={"level": 100001})
    test_place = env.unwrapped.agent_placements().training_place
    assert test_place is not None and test_place[0, -1] and test_place.sum() == 1
    env = gymnasium.make("arp/MazeI-train-v0")
    env.reset(options={"level": 1})
    assert env.unwrapped.agent_placements().training_place is None


def test_the_maze_env_puts_the_mouse_on_every_free_cell_through_its_own_state():
    env = gymnasium.make("arp/MazeIII-test-v0")
    start, _ = env.reset(options={"level": 100004})
    p = env.unwrapped.agent_placements()
    level = env.unwrapped.level
    assert len(p.cells) == (~level.walls).sum() - len(level.objects)
    assert p.goal == level.goal.position and len(p.distractors) == 2
    tile = 64 // level.size
    margin = (64 - tile * level.size) // 2
    for i in range(1, 6):  # frames i and 0 differ exactly on the tiles of their mouse cells
        changed = np.argwhere(np.abs(p.frames[i].astype(int) - p.frames[0]).sum(-1) > 0)
        cells = {tuple(int(v) for v in x) for x in (changed - margin) // tile}
        assert cells == {tuple(int(v) for v in p.cells[i]), tuple(int(v) for v in p.cells[0])}
    frame, *_ = env.step(4)  # a no-op: the mouse went back where it was
    assert np.array_equal(frame, start)


def test_reward_map_cli_writes_figures_for_mazes_and_expert_envs(tmp_path, capsys):
    out = tmp_path / "maps"
    main(["reward-map", "--envs", "[arp/MazeII-test-v0, arp/CoinRun-test-v0]", "--levels", "2",
          "--encoder", "{name: mini_clip, checkpoint: null}", "--expert", "coinrun_planner",
          "--out_dir", str(out), "--plot_levels", "2"])
    results = json.loads((out / "reward_map.json").read_text())
    maze, coinrun = results["arp/MazeII-test-v0"], results["arp/CoinRun-test-v0"]
    assert maze["kind"] == "placements" and coinrun["kind"] == "expert"
    assert maze["instruction"] == "Navigate a maze to collect the line."
    assert -1 <= maze["spearman"] <= 1 and len(maze["spearman_per_level"]) == 2
    assert maze["goal_vs_distractor_auc"] is None or 0 <= maze["goal_vs_distractor_auc"] <= 1
    assert coinrun["goal_vs_distractor_auc"] is None and -1 <= coinrun["spearman"] <= 1
    assert (out / "reward_map_arp_MazeII-test-v0.png").is_file()
    assert (out / "reward_map_arp_CoinRun-test-v0.png").is_file()
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))
    assert "arp reward-map: arp/MazeII-test-v0 over 2 levels" in capsys.readouterr().out


def test_reward_auc_is_the_chance_a_positive_outscores_a_negative():
    assert reward_auc(np.array([80.0, 90.0]), np.array([70.0, 85.0])) == pytest.approx(0.75)
    assert reward_auc(np.array([81.0]), np.array([80.0])) == 1.0
    assert np.isnan(reward_auc(np.array([1.0]), np.array([])))


def test_pickup_cup_reward_map_compares_target_and_distractor_and_the_lift(tmp_path):
    out = tmp_path / "cup"
    main(["reward-map", "--envs", "[arp/PickUpCup-train-v0]", "--levels", "2",
          "--encoder", "{name: mini_clip, checkpoint: null}", "--expert", "pickup_cup_script",
          "--distractor_expert", "{name: pickup_cup_script, cup: distractor}",
          "--out_dir", str(out)])
    cup = json.loads((out / "reward_map.json").read_text())["arp/PickUpCup-train-v0"]
    assert cup["kind"] == "expert" and cup["distractor_episodes"] == 2
    assert 0 <= cup["goal_vs_distractor_auc"] <= 1 and cup["goal_frame_lift_share"] in (0, 0.5, 1)
    assert isinstance(cup["goal_frame_lift"], float)
    assert (out / "reward_map_arp_PickUpCup-train-v0.png").is_file()


def test_reward_map_needs_an_expert_where_the_env_has_no_placements(tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["reward-map", "--envs", "[arp/CoinRun-test-v0]", "--levels", "1",
              "--encoder", "{name: mini_clip, checkpoint: null}", "--out_dir", str(tmp_path)])
    message = str(info.value.code)
    assert message.startswith("arp reward-map: error:") and "\n" not in message
    assert "arp/CoinRun-test-v0 has no agent placements; give `expert`" in message


def test_reward_map_takes_an_image_reward_with_the_experts_goal_frames(tmp_path):
    out = tmp_path / "gc"
    maps = reward_map(envs=["arp/MazeI-test-v0"], levels=1,
                      encoder={"name": "mini_clip", "checkpoint": None},
                      reward={"name": "goal_image"}, expert="maze_bfs", out_dir=str(out))
    written = json.loads((out / "reward_map.json").read_text())
    assert written["arp/MazeI-test-v0"]["kind"] == "placements"
    assert -1 <= written["arp/MazeI-test-v0"]["spearman"] <= 1
    # the stage returns what it wrote (NaN as null: a level without distractors has no AUC)
    assert maps.path == out / "reward_map.json" and maps.figures == written
    assert maps.figures["arp/MazeI-test-v0"]["auc_per_level"] == [None]
    assert maps.images == {"arp/MazeI-test-v0": out / "reward_map_arp_MazeI-test-v0.png"}
    assert maps.images["arp/MazeI-test-v0"].is_file()


@pytest.mark.parametrize("task", ["maze_i", "maze_ii", "maze_iii", "coinrun", "pickup_cup"])
def test_every_shipped_reward_map_config_runs(task, tmp_path):
    config = Path(__file__).resolve().parents[1] / "configs" / "tasks" / task / "reward_map.yaml"
    main(["reward-map", "--config", str(config), "--levels", "1",
          "--encoder", "{name: mini_clip, checkpoint: null}", "--out_dir", str(tmp_path)])
    results = json.loads((tmp_path / "reward_map.json").read_text())
    assert set(results) == set(yaml.safe_load(config.read_text())["envs"])
