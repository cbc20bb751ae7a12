"""The scripted Pick Up Cup expert: succeeds on train and test levels, recovers from a missed
grasp, a short and an overshot approach and a short descent (its perturbed episodes, issue
23), and feeds `arp collect` a store of float keypoint actions (and wrist frames) that replays."""

import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml

from arp_lightning.cli import main
from arp_lightning.expert import run_episode, success_rate
from arp_lightning.registry import ENVS, EXPERTS
from arp_lightning.store import TrajectoryStore
from arp_lightning_plugins.experts.pickup_cup_perturbations import (
    DEFAULT_KINDS,
    DESCENT_PHASE_KINDS,
    DISTANCES,
    KINDS,
    draw_perturbation,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "tasks" / "pickup_cup"


def test_the_expert_lifts_the_red_cup_on_train_and_test_levels():
    expert = EXPERTS.build("pickup_cup_script")
    for env_id in ("arp/PickUpCup-train-v0", "arp/PickUpCup-test-v0"):
        env = gymnasium.make(env_id)
        episode = run_episode(expert, env, seed=0)
        assert episode.success and episode.terminated and episode.rewards[-1] == 1.0
        assert len(episode.actions) <= 6 and episode.actions.dtype == np.float32
        assert success_rate(expert, env, num_episodes=3, seed=10) == 1.0


def test_the_expert_picks_up_the_distractor_when_told_to():
    expert = EXPERTS.build({"name": "pickup_cup_script", "cup": "distractor"})
    env = gymnasium.make("arp/PickUpCup-train-v0")
    episode = run_episode(expert, env, options={"level": 4})
    game = env.unwrapped
    assert episode.terminated and not episode.success and game.holding_distractor
    assert game.distractor_position[2] > game.target_cup_position[2] + game.variant.lift_height
    with pytest.raises(ValueError, match="cup must be one of"):
        EXPERTS.build({"name": "pickup_cup_script", "cup": "blue"})


def test_mixed_demonstrations_lift_the_other_cup_on_the_levels_drawn_for_it():
    expert = EXPERTS.build({"name": "pickup_cup_script", "distractor_fraction": 0.5})
    env = gymnasium.make("arp/PickUpCup-dev-near-v0")
    cups = {}
    for level in range(6):
        episode = run_episode(expert, env, options={"level": level})
        cups[level], game = expert.episode_cup, env.unwrapped
        assert episode.terminated and episode.success == (cups[level] == "target")
        assert game.holding_distractor == (cups[level] == "distractor")
    assert set(cups.values()) == {"target", "distractor"}
    swapped = 0
    for level in range(400):  # the draw is the level's: the same cups again, at the fraction
        env.reset(options={"level": level})
        expert.reset(env)
        swapped += expert.episode_cup == "distractor"
        assert level not in cups or expert.episode_cup == cups[level]
    assert 0.42 < swapped / 400 < 0.58
    flipped = EXPERTS.build({"name": "pickup_cup_script", "cup": "distractor",
                             "distractor_fraction": 0.5})
    assert all((flipped.drawn_cup(level) == "target") == (cup == "distractor")
               for level, cup in cups.items())
    never = EXPERTS.build("pickup_cup_script")
    never.reset(env)
    assert never.episode_cup == "target"
    with pytest.raises(ValueError, match="distractor_fraction must be in"):
        EXPERTS.build({"name": "pickup_cup_script", "distractor_fraction": -0.1})


def test_a_noisy_first_approach_is_corrected_and_still_succeeds():
    clean = EXPERTS.build("pickup_cup_script")
    noisy = EXPERTS.build({"name": "pickup_cup_script", "approach_noise": 0.05})
    env = gymnasium.make("arp/PickUpCup-train-v0")
    longer = 0
    for level in range(6):
        a = run_episode(clean, env, options={"level": level})
        b = run_episode(noisy, env, options={"level": level})
        assert a.success and b.success
        assert not np.allclose(a.actions[0], b.actions[0])
        longer += len(b.actions) > len(a.actions)  # the correction is one more keypoint
        again = run_episode(noisy, env, options={"level": level})
        assert np.array_equal(again.actions, b.actions)  # the miss is the level's
    assert longer >= 4
    with pytest.raises(ValueError, match="approach_noise must be >= 0"):
        EXPERTS.build({"name": "pickup_cup_script", "approach_noise": -1})


def test_the_expert_reopens_and_grasps_again_after_closing_on_nothing():
    expert = EXPERTS.build("pickup_cup_script")
    env = gymnasium.make("arp/PickUpCup-train-v0")
    env.reset(options={"level": 3})
    expert.reset(env)
    env.step(np.array([0.0, 0.0, -0.5, 1.0], np.float32))  # closes in mid-air
    assert env.unwrapped.gripper_closed and not env.unwrapped.holding_target
    assert expert.act(env)[3] < 0  # opens first
    terminated = truncated = False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(expert.act(env))
    assert info["success"] and reward == 1.0


def _perturbed_episode(kind: str, env_id: str, level: int):
    """The expert's episode on ``level`` with ``kind`` of mistake: the perturbation, the
    gripper's position, closed and holding state right after the mistaken move, the cup's
    and the gripper's start, the last info and the number of actions."""
    expert = EXPERTS.build({"name": "pickup_cup_script", "perturbed_fraction": 1.0,
                            "perturbations": [kind]})
    env = gymnasium.make(env_id)
    env.reset(options={"level": level})
    expert.reset(env)
    game = env.unwrapped
    start, cup = game.gripper_position, game.target_cup_position
    after, actions, done = None, 0, False
    while not done:
        pending = expert.pending
        _, _, terminated, truncated, info = env.step(expert.act(env))
        actions, done = actions + 1, terminated or truncated
        if pending and not expert.pending:
            after = (game.gripper_position, game.gripper_closed, game.holding_target)
    return expert.perturbation, after, start, cup, info, actions


@pytest.mark.parametrize(("kind", "env_id", "level"), [
    ("missed_grasp", "arp/PickUpCup-train-v0", 3),
    ("missed_grasp", "arp/PickUpCup-test-v0", 100003),  # beside the cup at the reach's edge
    ("short", "arp/PickUpCup-train-v0", 3),
    ("short", "arp/PickUpCup-test-v0", 100001),
    ("overshoot", "arp/PickUpCup-train-v0", 3),
    ("overshoot", "arp/PickUpCup-test-v0", 100005),  # beyond the reach: stops at its edge
    ("short_descent", "arp/PickUpCup-train-v0", 3),
    ("short_descent", "arp/PickUpCup-test-v0", 100001),
])
def test_the_expert_recovers_from_each_kind_of_mistake(kind, env_id, level):
    perturbation, after, start, cup, info, actions = _perturbed_episode(kind, env_id, level)
    assert perturbation.kind == kind and after is not None
    here, closed, holding = after
    off = float(np.hypot(*(here[:2] - cup[:2])))
    if kind == "missed_grasp":  # closed on nothing at grasp height, beside the cup
        assert closed and not holding and off > 0.06 and here[2] < 0.06
    elif kind == "short_descent":  # open over the cup, 3-8 cm above the grasp height
        assert not closed and off < 0.01 and 0.07 - 0.01 < here[2] < 0.12 + 0.01
    else:  # at hover height, off the cup along the way from the start
        way = (cup[:2] - start[:2]) / np.hypot(*(cup[:2] - start[:2]))
        along = float(np.dot(here[:2] - cup[:2], way))
        assert not closed and off > 0.03 and (along < 0 if kind == "short" else along > 0)
    assert info["success"] and actions == (8 if kind == "missed_grasp" else 5)  # clean: 4


def test_perturbed_levels_are_drawn_from_the_level_seed_at_the_given_fraction():
    draws = [draw_perturbation(level, 0.5) for level in range(500)]
    perturbed = [d for d in draws if d is not None]
    assert 0.42 < len(perturbed) / 500 < 0.58
    assert {d.kind for d in perturbed} == set(DEFAULT_KINDS)  # not short_descent: opt-in
    assert all(0.04 <= d.distance <= 0.12 for d in perturbed)
    assert draws[:20] == [draw_perturbation(level, 0.5) for level in range(20)]
    assert all(draw_perturbation(level, 0.0) is None for level in range(100))
    only = {draw_perturbation(level, 1.0, ["short"]).kind for level in range(50)}
    assert only == {"short"}
    every_kind = [draw_perturbation(level, 1.0, KINDS) for level in range(200)]
    assert {d.kind for d in every_kind} == set(KINDS)
    assert all(DISTANCES[d.kind][0] <= d.distance <= DISTANCES[d.kind][1] for d in every_kind)
    clean = EXPERTS.build("pickup_cup_script")
    env = gymnasium.make("arp/PickUpCup-train-v0")
    env.reset(options={"level": 3})
    clean.reset(env)
    assert clean.perturbation is None and not clean.pending
    for bad, message in (({"perturbed_fraction": 1.5}, "perturbed_fraction must be in"),
                         ({"perturbations": ["wobble"]}, "perturbations must be a non-empty")):
        with pytest.raises(ValueError, match=message):
            EXPERTS.build({"name": "pickup_cup_script", **bad})


def test_arp_plugins_lists_the_envs_and_the_expert_without_importing_pybullet(capsys):
    main(["plugins"])
    out = capsys.readouterr().out
    for name in ("arp/PickUpCup-train-v0", "arp/PickUpCup-test-v0", "pickup_cup_script"):
        assert name in out
    code = ("import sys, arp_lightning; from arp_lightning.registry import ENVS, EXPERTS; "
            "ENVS.names(), EXPERTS.names(); print('pybullet' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.strip() == "False", proc.stderr


def test_the_collect_configs_name_registered_parts():
    paper = yaml.safe_load((CONFIGS / "data.yaml").read_text())
    recovery = yaml.safe_load((CONFIGS / "data_recovery.yaml").read_text())
    assert paper["splits"]["train"]["episodes"] == 100
    assert recovery["expert"] == {"name": "pickup_cup_script", "perturbed_fraction": 0.5}
    assert recovery["env_kwargs"]["wrist_camera"] is True
    assert "wrist_camera" not in paper["env_kwargs"]
    mixed = yaml.safe_load((CONFIGS / "data_dev_mixed.yaml").read_text())
    assert mixed["keep_failures"] is True and 0 < mixed["expert"]["distractor_fraction"] < 0.5
    for config in (paper, recovery, mixed):
        assert EXPERTS.build(config["expert"]).drives
        envs = [config["env"], *(s["env"] for s in config["splits"].values() if "env" in s)]
        assert all(e in ENVS for e in envs)


def test_cli_collect_writes_float_actions_that_replay(tmp_path):
    splits = "{train: {episodes: 2, seed: 0}, test: {env: arp/PickUpCup-test-v0, episodes: 1}}"
    main(["collect", "--config", str(CONFIGS / "data.yaml"), "--out_dir", str(tmp_path),
          "--splits", splits])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["test.h5", "train.h5"]
    train = TrajectoryStore(tmp_path / "train.h5")
    assert train.num_episodes == 2 and train.success.all()
    assert train.action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert train.instruction.startswith("grasp the red cup")
    actions = train.read("actions")
    assert actions.dtype == np.float32 and actions.shape == (train.num_steps, 4)
    env = gymnasium.make(train.env_id)
    for e in range(train.num_episodes):
        ep = train.episode(e)
        assert ep.env_rewards[-1] == 1.0 and ep.terminated[-1]
        frames = [env.reset(options={"level": ep.level_seed})[0]]
        frames += [env.step(a)[0] for a in ep.actions]
        np.testing.assert_array_equal(np.stack(frames),
                                      np.concatenate([ep.frames, ep.final_frame[None]]))
    test = TrajectoryStore(tmp_path / "test.h5")
    assert test.success.all() and min(test.level_seeds) >= 100000


def test_cli_collect_with_the_wrist_camera_records_its_frames_beside_the_front_ones(tmp_path):
    main(["collect", "--config", str(CONFIGS / "data.yaml"), "--out_dir", str(tmp_path),
          "--splits", "{train: {episodes: 1, seed: 0}}",
          "--env_kwargs", "{frame_size: 16, wrist_camera: true}"])
    store = TrajectoryStore(tmp_path / "train.h5")
    assert store.views == ("wrist",) and store.env_kwargs["wrist_camera"] is True
    env = gymnasium.make(store.env_id, **store.env_kwargs)
    ep = store.episode(0)
    _, info = env.reset(options={"level": ep.level_seed})
    wrist = [info["wrist_frame"]] + [env.step(a)[4]["wrist_frame"] for a in ep.actions]
    np.testing.assert_array_equal(np.stack(wrist), store.view_frames("wrist", 0))
    assert not np.array_equal(store.view_frames("wrist", 0)[:-1], ep.frames)


@pytest.mark.parametrize("kind", KINDS)
def test_a_mistake_keeps_the_move_the_expert_meant_as_its_label(kind):
    """DART's label: the executed mistake differs from the move the clean expert makes from
    the same state, and only there; a clean expert records nothing."""
    clean = EXPERTS.build("pickup_cup_script")
    assert not clean.records_intended_actions
    expert = EXPERTS.build({"name": "pickup_cup_script", "perturbed_fraction": 1.0,
                            "perturbations": [kind]})
    assert expert.records_intended_actions
    env = gymnasium.make("arp/PickUpCup-train-v0")
    episode = run_episode(expert, env, options={"level": 3})
    assert episode.success and episode.intended_actions.shape == episode.actions.shape
    differs = np.flatnonzero(np.any(episode.intended_actions != episode.actions, axis=1))
    assert differs.tolist() == [1 if kind in DESCENT_PHASE_KINDS else 0]  # descent: move 1
    reference = run_episode(clean, env, options={"level": 3})
    assert reference.intended_actions is None
    step = int(differs[0])  # the mistake came from the state the clean expert was in
    np.testing.assert_array_equal(episode.intended_actions[step], reference.actions[step])
    noisy = EXPERTS.build({"name": "pickup_cup_script", "approach_noise": 0.05})
    missed = run_episode(noisy, env, options={"level": 3})
    np.testing.assert_array_equal(missed.intended_actions[0], reference.actions[0])
    assert not np.array_equal(missed.actions[0], reference.actions[0])


def test_cli_collect_of_recoveries_stores_the_intended_actions_beside_the_executed(tmp_path):
    expert = "{name: pickup_cup_script, perturbed_fraction: 1.0, perturbations: [short]}"
    main(["collect", "--config", str(CONFIGS / "data.yaml"), "--out_dir",
          str(tmp_path / "mistakes"), "--splits", "{train: {episodes: 2, seed: 0}}",
          "--expert", expert])
    main(["collect", "--config", str(CONFIGS / "data.yaml"), "--out_dir",
          str(tmp_path / "clean"), "--splits", "{train: {episodes: 2, seed: 0}}"])
    store = TrajectoryStore(tmp_path / "mistakes" / "train.h5")
    clean = TrajectoryStore(tmp_path / "clean" / "train.h5")
    assert store.intended_actions_key == "intended_actions" and clean.intended_actions_key is None
    intended, executed = store.read("intended_actions"), store.read("actions")
    first = store.offsets[:-1]
    assert np.all(np.any(intended[first] != executed[first], axis=1))  # every first approach
    np.testing.assert_array_equal(intended[first], clean.read("actions")[clean.offsets[:-1]])
    assert store.provenance["intended_actions"] is True
    assert clean.provenance["intended_actions"] is False
