import json
import math
from unittest.mock import Mock

import numpy as np
import pytest
import torch

from arp_lightning.encoder import Encoder, EncoderError
from arp_lightning.evaluation import scores
from arp_lightning.evaluation.frame_memo import FrameMemo
from arp_lightning.evaluation.rollout import (
    EpisodeRecord,
    OnlineReturn,
    reward_model_from_label,
    rollout,
)
from arp_lightning.evaluation.scores import aggregate, expert_normalized_score, expert_reference
from arp_lightning.models.adapter_finetuner import AdaptedEncoder
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from arp_lightning.models.policy import RolloutContext
from arp_lightning.returns import next_return, target_return
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning.store import TrajectoryStore
from tests.tiny_store import write_tiny_store

ENV = "arp/MazeI-test-v0"
LABEL = {
    "encoder": '{"name": "mini_clip", "checkpoint": null}',
    "reward": '{"name": "cosine", "scale": 100.0}',
    "instruction": "Navigate a maze to collect the yellow cheese.",
    "reward_offset": 2.0,
    "return_scale": 10.0,
}


def test_online_return_update_subtracts_the_normalized_reward():
    current = torch.tensor([1.0, 0.5])
    reward = torch.tensor([4.0, 2.0])
    # R_{t+1} = R_t - (r_t - m) / scale with m = 2, scale = 10
    assert torch.allclose(next_return(current, reward, LABEL), torch.tensor([0.8, 0.5]))


def test_target_return_is_a_quantile_of_episode_returns(tmp_path):
    store = TrajectoryStore(write_tiny_store(tmp_path / "s.h5"))  # R_0 = lengths 3, 6, 2, 5
    assert target_return(store, "arp", 0.5) == pytest.approx(4.0)
    assert target_return(store, "arp", 1.0) == pytest.approx(6.0)
    with pytest.raises(ValueError, match="quantile"):
        target_return(store, "arp", 1.5)


def test_expert_normalized_score():
    assert expert_normalized_score(0.5, 0.8) == pytest.approx(0.625)
    assert math.isnan(expert_normalized_score(0.5, 0.0))


def test_expert_reference_is_measured_once_and_cached(tmp_path, monkeypatch):
    kwargs = {"max_episode_steps": 200}
    first = expert_reference(ENV, [100001, 100002], "maze_bfs", tmp_path, kwargs)
    assert first.success.tolist() == [True, True]
    assert first.goal_frames.shape == (2, 64, 64, 3)

    def no_expert(spec):
        raise AssertionError("the expert ran again")

    monkeypatch.setattr(scores.EXPERTS, "build", no_expert)
    again = expert_reference(ENV, [100001, 100002], "maze_bfs", tmp_path, kwargs)
    assert np.array_equal(again.goal_frames, first.goal_frames)


def test_aggregate():
    records = [EpisodeRecord(0, True, 10), EpisodeRecord(1, False, 30)]
    scores = aggregate(records)
    assert {k: scores[k] for k in ("success_rate", "episode_length")} == {
        "success_rate": 0.5, "episode_length": 20.0}
    assert math.isnan(scores["goal_misgeneralization"])  # the envs declared none
    records[1].misgeneralized, records[0].misgeneralized = True, False
    assert aggregate(records)["goal_misgeneralization"] == 0.5


def test_rollout_context_matches_training_windows():
    ctx = RolloutContext(batch=1, context_length=3, frame_stack=2, device="cpu")
    for t in range(2):
        stacked = ctx.push_frame(torch.tensor([[float(t + 1)]]))
        ctx.push_step(stacked.reshape(1, -1), torch.tensor([5.0 - t]), t)
    assert ctx.mask.tolist() == [[False, True, True]]
    assert ctx.timesteps.tolist() == [[0, 0, 1]]
    assert ctx.returns.tolist() == [[0.0, 5.0, 4.0]]
    assert ctx.embeddings[0].tolist() == [[0.0, 0.0], [0.0, 1.0], [1.0, 2.0]]


def _tiny_greedy_policy() -> ARPDecisionTransformer:
    """A return-conditioned ARP-DT on a tiny CNN that plays its most probable action."""
    torch.manual_seed(0)
    return ARPDecisionTransformer(
        obs_encoder={"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2},
        transformer={"width": 16, "heads": 2}, sample_actions=False,
    ).eval()


def test_batched_rollout_equals_one_env_at_a_time():
    policy = _tiny_greedy_policy()
    reward_model = reward_model_from_label(LABEL)
    levels = [100003, 100004, 100005]
    kwargs = dict(online=OnlineReturn(reward_model, LABEL, 1.0), record=3,
                  env_kwargs={"max_episode_steps": 12})
    batched = rollout(policy, ENV, levels, batch_size=3, **kwargs)
    single = rollout(policy, ENV, levels, batch_size=1, **kwargs)
    for a, b in zip(batched, single, strict=True):
        assert (a.level, a.success, a.length) == (b.level, b.success, b.length)
        assert a.length == len(a.rewards) == len(a.frames) - 1
        assert np.allclose(a.rewards, b.rewards, atol=1e-4)
        assert a.returns[0] == 1.0
        # R_{t+1} = R_t - (r_t - m) / scale along the whole episode
        expected = 1.0 - np.cumsum((np.array(a.rewards[:-1]) - 2.0) / 10.0)
        assert np.allclose(a.returns[1:], expected, atol=1e-4)


def test_a_constant_reward_control_makes_the_return_count_steps():
    policy = _tiny_greedy_policy()
    online = OnlineReturn(reward_model_from_label(LABEL), LABEL, 1.0, constant_reward=3.0)
    for record in rollout(policy, ENV, [100003, 100004], online=online, record=2,
                          env_kwargs={"max_episode_steps": 6}):
        # every step subtracts (c - m) / scale = (3 - 2) / 10, whatever the frame shows
        assert np.allclose(record.returns, 1.0 - 0.1 * np.arange(record.length), atol=1e-6)
        assert record.rewards == [3.0] * record.length


def test_the_mean_reward_control_subtracts_the_labels_mean_reward(tmp_path):
    from arp_lightning.evaluation.evaluate import Deployment
    from arp_lightning.returns import mean_reward
    from arp_lightning.store import write_step_group

    path = write_tiny_store(tmp_path / "s.h5", lengths=(3, 1))
    write_step_group(path, "labels", "varied", {"reward": np.array([1, 2, 3, 6], np.float32),
                                                "return": np.zeros(4, np.float32)}, {})
    store = TrajectoryStore(path)
    assert mean_reward(store, "varied") == pytest.approx(3.0)
    store.close()
    with pytest.raises(ValueError, match=r"^online_rewards: 'average' is not one of measured, "
                                         r"mean$"):
        Deployment.from_store(None, str(path), "varied", 0.9, online_rewards="average")


def test_aggregate_counts_how_episodes_ended():
    records = [EpisodeRecord(0, True, 3, False, "success"),
               EpisodeRecord(1, False, 9, True, "distractor_lifted"),
               EpisodeRecord(2, False, 50, False, "timed_out"),
               EpisodeRecord(3, False, 50, False, "timed_out")]
    out = aggregate(records, outcomes=("success", "distractor_lifted", "target_fallen",
                                       "timed_out"))
    assert out["outcome/success"] == 0.25 and out["outcome/distractor_lifted"] == 0.25
    assert out["outcome/target_fallen"] == 0.0 and out["outcome/timed_out"] == 0.5
    assert out["goal_misgeneralization"] == 0.25
    assert not any(k.startswith("outcome/") for k in aggregate(records))  # none declared


def test_a_pickup_cup_rollout_names_how_each_episode_ended():
    """An untrained policy on Pick Up Cup runs out of moves: "running" at the step limit is
    "timed_out", and the scores hold every outcome's share."""
    from arp_lightning.evaluation.evaluate import Deployment, RolloutSettings, evaluate_policy
    from tests.test_arp_rssm import tiny_model

    policy = tiny_model(conditioning="none").eval()  # the RSSM baseline: no reward
    metrics, played = evaluate_policy(
        policy, Deployment(None, None, 0.0, {"max_episode_steps": 2}),
        {"test": "arp/PickUpCup-test-v0"}, episodes=2,
        settings=RolloutSettings(expert="pickup_cup_script", cache_dir=None), record=0)
    assert [r.outcome for r in played["test"]] == ["timed_out", "timed_out"]
    assert metrics["test/outcome/timed_out"] == 1.0 and metrics["test/outcome/success"] == 0.0


def test_frame_memo_computes_each_distinct_frame_once():
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (3, 4, 4, 3), np.uint8))

    def features(batch):
        flat = batch.flatten(1).float()
        return {"sum": flat.sum(1), "first": flat[:, :2]}

    computed = []
    memo = FrameMemo(lambda batch: computed.append(len(batch)) or features(batch), max_frames=3)
    for batch, new in (([0, 1, 0], 2), ([2, 1], 1), ([0, 2], 0)):
        out = memo(frames[batch])
        assert computed.pop() == new if new else not computed  # only unseen frames, once
        assert torch.equal(out["sum"], features(frames[batch])["sum"])
        assert torch.equal(out["first"], features(frames[batch])["first"])
    tensor_memo = FrameMemo(lambda batch: batch.flatten(1).float().mean(1), max_frames=1)
    assert torch.equal(tensor_memo(frames[[1, 1]]), frames[[1, 1]].flatten(1).float().mean(1))
    tensor_memo(frames[[2]])
    assert len(tensor_memo.rows) == 1  # the first-seen frame dropped past max_frames
    with pytest.raises(ValueError, match="max_frames"):
        FrameMemo(features, max_frames=0)


def test_callbacks_log_scores_videos_and_cycle_consistency(tmp_path):
    import lightning.pytorch as pl
    from lightning.pytorch.loggers import TensorBoardLogger
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from arp_lightning.callbacks.rollout import CycleConsistencyEvaluation, RolloutEvaluation
    from arp_lightning.data.datamodule import TrajectoryDataModule
    from arp_lightning.store import write_step_group

    store = write_tiny_store(tmp_path / "train.h5", size=64)
    returns = TrajectoryStore(store).read("labels/arp/return")
    write_step_group(store, "labels", "arp", {"reward": returns, "return": returns}, LABEL)
    small = {"max_episode_steps": 6}
    rollouts = RolloutEvaluation({"test": ENV}, episodes=2, videos=1, cache_dir=str(tmp_path),
                                 env_kwargs=small)
    cycle = CycleConsistencyEvaluation(ENV, levels=2, attempts=2, cache_dir=str(tmp_path),
                                       env_kwargs=small)
    torch.manual_seed(0)
    policy = ARPDecisionTransformer(
        obs_encoder={"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2},
        transformer={"width": 16, "heads": 2},
    )
    trainer = pl.Trainer(max_epochs=1, logger=TensorBoardLogger(tmp_path, name="tb"),
                         callbacks=[rollouts, cycle], enable_progress_bar=False,
                         enable_checkpointing=False, enable_model_summary=False)
    trainer.fit(policy, datamodule=TrajectoryDataModule(str(store), num_workers=0))
    assert rollouts.last_metrics["test/expert_success_rate"] == 0.0  # 6 steps are too few
    assert "eval/test/success_rate" in trainer.callback_metrics
    assert rollouts.last_metrics["test/goal_misgeneralization"] == 0.0  # not in the corner
    assert "cycle/succ_fail_within_level" in trainer.callback_metrics
    events = EventAccumulator(str(tmp_path / "tb" / "version_0")).Reload()
    assert "rollout/test/video_0" in events.Tags()["images"]
    assert "eval/test/goal_misgeneralization" in events.Tags()["scalars"]


def test_goal_conditioned_rollout_with_goal_image_reward(tmp_path):
    label = {**LABEL, "reward": '{"name": "goal_image"}'}
    reward_model = reward_model_from_label(label)
    levels = [100006, 100007]
    goals = expert_reference(ENV, levels, "maze_bfs", tmp_path).goal_frames
    torch.manual_seed(0)
    policy = ARPDecisionTransformer(
        obs_encoder={"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2},
        transformer={"width": 16, "heads": 2}, conditioning="text", goal_conditioned=True,
        return_loss={"weight": 0.0},
        instruction="collect the cheese", text_encoder={"name": "mini_clip", "checkpoint": None},
    ).eval()
    records = rollout(policy, ENV, levels, OnlineReturn(reward_model, label, 0.0),
                      goal_frames=goals, record=2, env_kwargs={"max_episode_steps": 4})
    for r, goal in zip(records, goals, strict=True):
        first = reward_model.rewards_from_embeddings(
            reward_model.embed(r.frames[0][None]), reward_model.embed(goal[None]))
        assert r.rewards[0] == pytest.approx(float(first[0]), abs=1e-4)
        assert r.rewards[0] <= 0.0  # minus a distance to the goal frame


def _tiny_arp_dt_plus(batch_size=256):
    """A frozen-features policy on a random mini-CLIP and a reward from adapters over it."""
    torch.manual_seed(0)
    base = json.loads(LABEL["encoder"])
    policy = ARPDecisionTransformer(
        obs_encoder={"name": "frozen_features", "encoder": base, "hidden_dim": 16, "out_dim": 8},
        transformer={"width": 16, "heads": 2}, sample_actions=False,
    ).eval()
    encoder = AdaptedEncoder(base, hidden=16, batch_size=batch_size)
    return policy, RewardModel(encoder, build_reward(json.loads(LABEL["reward"])),
                               LABEL["instruction"])


def test_one_pass_gives_the_adapted_and_the_base_embeddings():
    policy, reward_model = _tiny_arp_dt_plus(batch_size=2)
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (5, 64, 64, 3), np.uint8))
    base = policy.obs_encoder.encoder
    both = reward_model.embed_with_bases(frames)
    assert list(both) == [reward_model.encoder.fingerprint, base.fingerprint]
    assert torch.equal(both[reward_model.encoder.fingerprint], reward_model.embed(frames))
    assert torch.allclose(both[base.fingerprint], base.encode_images(frames), rtol=0, atol=1e-6)
    assert list(base.encode_images_with_bases(frames)) == [base.fingerprint]
    with pytest.raises(EncoderError, match="empty"):
        reward_model.embed_with_bases(frames[:0])


def test_shared_vision_pass_plays_as_the_two_pass_rollout(monkeypatch):
    policy, reward_model = _tiny_arp_dt_plus()
    kwargs = dict(online=OnlineReturn(reward_model, LABEL, 1.0), record=3,
                  env_kwargs={"max_episode_steps": 12})
    levels = [100003, 100004, 100005]
    policy_pixels = Mock(wraps=policy.obs_encoder.encoder.forward_pixels)
    monkeypatch.setattr(policy.obs_encoder.encoder, "forward_pixels", policy_pixels)
    shared = rollout(policy, ENV, levels, **kwargs)
    assert not policy_pixels.called
    # the two-pass path: an adapted encoder that does not offer its base's embeddings
    monkeypatch.setattr(AdaptedEncoder, "forward_pixels_with_bases",
                        Encoder.forward_pixels_with_bases)
    two_pass = rollout(policy, ENV, levels, **kwargs)
    # one vision pass per step at most, and each distinct frame through it once (FrameMemo)
    assert 0 < policy_pixels.call_count <= max(r.length for r in two_pass)
    encoded = sum(len(call.args[0]) for call in policy_pixels.call_args_list)
    assert encoded == len({f.tobytes() for r in two_pass for f in r.frames[:r.length]})
    for a, b in zip(shared, two_pass, strict=True):
        assert (a.level, a.success, a.length) == (b.level, b.success, b.length)
        assert a.rewards == b.rewards and a.returns == b.returns


def test_evaluation_plays_with_the_env_kwargs_the_store_was_collected_with(tmp_path,
                                                                          monkeypatch):
    from arp_lightning.evaluation import evaluate as evaluate_module
    from arp_lightning.evaluation.evaluate import Deployment, RolloutSettings, evaluate_policy
    from arp_lightning.stages.collect import Split, collect

    collect(env=ENV, expert="maze_bfs", out_dir=str(tmp_path),
            splits={"train": Split(episodes=1)}, env_kwargs={"frame_size": 32})
    deployment = Deployment.from_store(None, str(tmp_path / "train.h5"), None, 0.9)
    assert deployment.env_kwargs == {"frame_size": 32}
    made = []

    def levels(env_id, episodes, seed, env_kwargs):
        made.append(env_kwargs)
        raise StopIteration

    monkeypatch.setattr(evaluate_module, "evaluation_levels", levels)
    for given, used in ((None, {"frame_size": 32}),
                        ({"max_episode_steps": 5}, {"frame_size": 32, "max_episode_steps": 5}),
                        ({"frame_size": 48}, {"frame_size": 48})):
        with pytest.raises(StopIteration):
            evaluate_policy(None, deployment, {"test": ENV},
                            settings=RolloutSettings(env_kwargs=given))
        assert made.pop() == used
