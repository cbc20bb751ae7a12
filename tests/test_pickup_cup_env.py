"""Pick Up Cup in pybullet: Gymnasium conformance, seeded levels, the region split, success
and failure detection, variants as data, the process-parallel vector env, the episode limit,
the reach, and the wrist camera."""

import dataclasses

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from arp_lightning.registry import ENVS
from arp_lightning_plugins.envs.pickup_cup import VariantError, load_variant
from arp_lightning_plugins.envs.pickup_cup.arm import REACH_RADIUS
from arp_lightning_plugins.envs.pickup_cup.env import MAX_TRANSLATION, PickUpCupEnv
from arp_lightning_plugins.envs.pickup_cup.geometry import CUP_HEIGHT, CUP_RADIUS, MIN_CUP_DISTANCE
from arp_lightning_plugins.envs.pickup_cup.layout import region_x, sample_layout
from arp_lightning_plugins.envs.pickup_cup.vector import PickUpCupVectorEnv
from tests.rollouts import play

IDS = ["arp/PickUpCup-train-v0", "arp/PickUpCup-test-v0"]
INSTRUCTION = "grasp the red cup and lift it off the surface with the robotic arm."


@pytest.mark.parametrize("env_id", IDS)
def test_registered_ids_pass_check_env(env_id):
    assert env_id in ENVS.names()
    env = gymnasium.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.unwrapped.instruction == INSTRUCTION
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert env.observation_space.shape == (64, 64, 3) and env.spec.max_episode_steps == 50
    env.close()


def test_same_seed_same_frames_whatever_came_before():
    actions = np.random.default_rng(0).uniform(-1, 1, (4, 4)).astype(np.float32)
    env, fresh = PickUpCupEnv(), PickUpCupEnv()
    a, level_a = play(env, 3, actions)
    play(env, 4, actions[::-1])
    b, level_b = play(env, 3, actions)
    c, level_c = play(fresh, 3, actions)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert level_a == level_b == level_c
    d, level_d = play(fresh, 5, actions)
    assert level_d != level_a and not np.array_equal(a[0], d[0])


def test_every_target_cup_lies_in_its_region_and_apart_from_the_distractor():
    train, test = load_variant("pickup_cup_train"), load_variant("pickup_cup_test")
    border = region_x((0.8, 0.8))[0]
    for variant, inside in ((train, lambda x0, x1: x1 <= border), (test, lambda x0, x1:
                                                                      x0 >= border)):
        for seed in range(2000):
            layout = sample_layout(variant, seed)
            x = layout.target.xy[0]
            assert inside(x - CUP_RADIUS, x + CUP_RADIUS), (variant.id, seed)
            gap = np.subtract(layout.target.xy, layout.distractor.xy)
            assert np.hypot(*gap) >= MIN_CUP_DISTANCE
            assert layout.target.colour == "red" and layout.distractor.colour != "red"
    env = PickUpCupEnv("pickup_cup_test")
    for seed in range(3):
        _, info = env.reset(seed=seed)
        cup = env.target_cup_position
        assert cup[0] - CUP_RADIUS >= border and info["level_seed"] >= 100000
        assert cup[2] == pytest.approx(CUP_HEIGHT / 2)


def test_the_dev_split_lies_inside_the_training_region_and_away_from_the_test_region():
    """dev-near + dev-far partition the training region (the far one where no dev-near
    demonstration puts a cup); the test region's cups appear in neither."""
    near, far = load_variant("pickup_cup_dev_near"), load_variant("pickup_cup_dev_far")
    test = load_variant("pickup_cup_test")
    edge, border = region_x((0.6, 0.6))[0], region_x((0.8, 0.8))[0]
    for variant, low, high in ((near, -np.inf, edge), (far, edge, border)):
        for seed in range(500):
            x = sample_layout(variant, variant.start_level + seed).target.xy[0]
            assert low <= x - CUP_RADIUS and x + CUP_RADIUS <= high, (variant.id, seed)
    assert far.target.region[1] <= test.target.region[0]  # no dev level shows the test region
    assert near.start_level + near.num_levels <= far.start_level  # nor dev-near's levels


def _toward(env, goal, close):
    move = np.clip((np.asarray(goal) - env.gripper_position) / MAX_TRANSLATION, -1, 1)
    return np.array([*move, 1.0 if close else -1.0], np.float32)


def _pick(env, cup_position):
    """Scripted keypoints over one cup: above, down, close, up; the last step's outputs."""
    x, y, _ = cup_position
    for goal, close in (((x, y, 0.2), False), ((x, y, CUP_HEIGHT / 2), False),
                        ((x, y, CUP_HEIGHT / 2), True), ((x, y, 0.25), True)):
        out = env.step(_toward(env, goal, close))
        if out[2] or out[3]:
            return out
    return out


def test_lifting_the_red_cup_succeeds_and_lifting_the_distractor_fails():
    env = PickUpCupEnv()
    _, info = env.reset(options={"level": 7})
    assert info["outcome"] == "running" and not info["misgeneralized"]
    _, reward, terminated, truncated, info = _pick(env, env.target_cup_position)
    assert info["success"] and terminated and not truncated and reward == 1.0
    assert info["outcome"] == "success" and not info["misgeneralized"]
    assert env.holding_target and info["gripper_closed"] and info["gripper_opening"] > 0.04
    env.reset(options={"level": 7})
    _, reward, terminated, truncated, info = _pick(env, env.distractor_position)
    assert terminated and not info["success"] and reward == 0.0
    assert info["outcome"] == "distractor_lifted" and info["misgeneralized"]  # the wrong goal
    assert env.distractor_position[2] - CUP_HEIGHT / 2 >= env.variant.lift_height
    assert set(PickUpCupEnv.outcomes) == {"success", "distractor_lifted", "target_fallen",
                                          "timed_out"}


def test_variants_are_data_and_errors_name_the_field(tmp_path):
    data = {"instruction": "lift the green cup.", "target": {"colours": ["green"],
                                                             "region": [0.0, 0.5]},
            "distractor": None, "border": None, "frame_size": 32, "num_levels": 3}
    env = PickUpCupEnv(data)
    frame, _ = env.reset(seed=0)
    assert frame.shape == (32, 32, 3) and env.distractor_position is None
    assert env.instruction == "lift the green cup." and env.variant.max_episode_steps == 50
    assert PickUpCupEnv(data, frame_size=16).reset(seed=0)[0].shape == (16, 16, 3)
    bad = tmp_path / "bad.yaml"
    cases = {
        "target: {colours: [red], region: [0.5, 0.4]}": "target.region must be",
        "target: {colours: [teal], region: [0, 1]}": "unknown colour 'teal'",
        "target: {colours: [red], region: [0, 0.1]}": "too shallow to hold a cup",
        "target: {colours: [red], region: [0, 1]}\ndistractor: {colours: [red], "
        "region: [0, 1]}": "must differ from the target's",
        "target: {colours: [red], region: [0, 1]}\ncamera: {zoom: 2}": "unknown field 'zoom'",
        "target: {colours: [red], region: [0, 1]}\nframe_size: 512": "frame_size must be",
    }
    for body, message in cases.items():
        bad.write_text(f"instruction: lift it.\n{body}\n")
        with pytest.raises(VariantError, match=message) as error:
            load_variant(bad)
        assert str(bad) in str(error.value)
    with pytest.raises(VariantError, match="frame_size must be an integer in"):
        PickUpCupEnv(frame_size=300)


@pytest.mark.parametrize("num_workers", [0, 2])
def test_the_vector_env_equals_single_envs_step_for_step(num_workers):
    vec = gymnasium.make_vec("arp/PickUpCup-train-v0", num_envs=3, num_workers=num_workers,
                             vectorization_mode="vector_entry_point", max_episode_steps=2)
    assert isinstance(vec, PickUpCupVectorEnv) and vec.unwrapped.instruction == INSTRUCTION
    actions = np.random.default_rng(1).uniform(-1, 1, (5, 3, 4)).astype(np.float32)
    obs, info = vec.reset(seed=5, options={"level": [11, 12, 13]})
    steps = [vec.step(a) for a in actions]
    vec.close()
    np.testing.assert_array_equal(info["level_seed"], [11, 12, 13])
    for i in range(3):
        env = gymnasium.make("arp/PickUpCup-train-v0", max_episode_steps=2)
        frame, _ = env.reset(seed=5 + i, options={"level": 11 + i})
        np.testing.assert_array_equal(frame, obs[i])
        done = False
        for t, a in enumerate(actions):
            if done:  # NEXT_STEP autoreset: the next level, drawn by the sub-env's own rng
                frame, single = env.reset()
                reward, done = 0.0, False
            else:
                frame, reward, terminated, truncated, single = env.step(a[i])
                done = terminated or truncated
            v_frame, v_reward, v_term, v_trunc, v_info = steps[t]
            np.testing.assert_array_equal(frame, v_frame[i])
            assert (reward, done) == (v_reward[i], v_term[i] or v_trunc[i])
            assert single["level_seed"] == v_info["level_seed"][i]


def _steps_until_done(env) -> int:
    """Actions of doing nothing until the episode ends (it must end by truncation)."""
    env.reset(options={"level": 7})
    for n in range(1, 100):
        *_, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        if terminated or truncated:
            assert truncated and not terminated and not info["success"]
            return n
    raise AssertionError("the episode never ended")


def test_the_episode_limit_is_honoured_built_directly_made_or_vectorized():
    """The variant's max_episode_steps (50 shipped), or the caller's, above or below it."""
    assert load_variant("pickup_cup_train").max_episode_steps == 50
    three = dataclasses.replace(load_variant("pickup_cup_train"), max_episode_steps=3)
    assert _steps_until_done(PickUpCupEnv(three)) == 3
    assert _steps_until_done(PickUpCupEnv(three, max_episode_steps=2)) == 2
    made = gymnasium.make("arp/PickUpCup-train-v0", variant=three, max_episode_steps=5)
    assert made.spec.max_episode_steps == 5 and _steps_until_done(made) == 5  # above 3
    vec = gymnasium.make_vec("arp/PickUpCup-train-v0", num_envs=1, num_workers=0,
                             vectorization_mode="vector_entry_point", variant=three,
                             max_episode_steps=4)
    vec.reset(seed=0)
    truncated = [vec.step(np.zeros((1, 4), np.float32))[3][0] for _ in range(4)]
    vec.close()
    assert truncated == [False, False, False, True]


def test_a_move_beyond_the_reach_stops_at_its_edge_and_the_arm_can_come_back():
    env = PickUpCupEnv()
    env.reset(options={"level": 7})
    far = np.array([0.79, 0.19, 0.2])  # folded the arm onto the table on the way back before
    env.step(_toward(env, far, False))
    assert np.hypot(*env.gripper_position[:2]) == pytest.approx(REACH_RADIUS, abs=0.002)
    back = far - np.array([0.08, 0.04, 0.0])
    env.step(_toward(env, back, False))
    np.testing.assert_allclose(env.gripper_position, back, atol=0.005)


def _red(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 150) & (g < 80) & (b < 80)


def test_the_wrist_camera_moves_with_the_hand_and_the_front_view_stays_as_it_was():
    env = PickUpCupEnv(wrist_camera=True)
    plain = PickUpCupEnv()
    assert env.views == ("wrist",) and plain.views == ()
    front, info = env.reset(options={"level": 7})
    wrist = info["wrist_frame"]
    assert wrist.shape == front.shape and wrist.dtype == np.uint8
    np.testing.assert_array_equal(front, plain.reset(options={"level": 7})[0])
    cup = _red(front)
    assert cup.sum() > 3 and _red(wrist).any()  # the red cup is below the hand at home
    # only the arm moves: up and toward the robot's side, away from both cups
    moved, _, _, _, info = env.step(_toward(env, env.gripper_position + [-0.15, 0, 0.1],
                                            False))
    assert "wrist_frame" not in plain.step(np.zeros(4, np.float32))[4]
    np.testing.assert_array_equal(moved[cup], front[cup])
    assert (_red(info["wrist_frame"]) ^ _red(wrist)).sum() > 10  # the cup moved in the view
    vec = PickUpCupVectorEnv(2, num_workers=0, wrist_camera=True)
    _, vec_info = vec.reset(seed=0, options={"level": [7, 8]})
    vec.close()
    assert vec.views == ("wrist",) and vec_info["wrist_frame"].shape == (2, *front.shape)
    np.testing.assert_array_equal(vec_info["wrist_frame"][0], wrist)
    with pytest.raises(VariantError, match="wrist_camera must be true or false"):
        PickUpCupEnv(wrist_camera="yes")
