import numpy as np
import pytest
import torch

from arp_lightning.encoder import EncoderError, build_encoder
from arp_lightning.registry import REWARDS
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning_plugins.rewards.cosine import CosineReward
from arp_lightning_plugins.rewards.goal_image import GoalImageReward


@pytest.fixture(scope="module")
def encoder():
    return build_encoder({"name": "mini_clip", "checkpoint": None, "batch_size": 3})


def test_cosine_is_scaled_cosine_similarity_with_clip_scale_by_default():
    img, txt = torch.randn(5, 8), torch.randn(8)
    expected = 100 * (img @ txt) / (img.norm(dim=1) * txt.norm())
    assert torch.allclose(build_reward("cosine")(img, txt), expected, atol=1e-4)
    assert torch.allclose(CosineReward(scale=2.0)(img, txt), expected / 50, atol=1e-5)
    assert CosineReward().fingerprint != CosineReward(scale=2.0).fingerprint


def test_goal_image_is_minus_l2_distance():
    img, goal = torch.randn(4, 8), torch.randn(8)
    assert torch.allclose(GoalImageReward()(img, goal), -(img - goal).norm(dim=1), atol=1e-5)
    unit = torch.nn.functional.normalize
    assert torch.allclose(GoalImageReward(normalize=True)(img, goal),
                          -(unit(img, dim=1) - unit(goal, dim=0)).norm(dim=1), atol=1e-5)
    per_row = torch.randn(4, 8)
    assert torch.allclose(GoalImageReward()(img, per_row), -(img - per_row).norm(dim=1), atol=1e-5)


def test_rewards_are_registered_and_check_shapes():
    assert {"cosine", "goal_image"} <= set(REWARDS.names())
    with pytest.raises(EncoderError, match="same D"):
        CosineReward()(torch.zeros(2, 8), torch.zeros(4))


def test_reward_model_is_encoder_then_reward(encoder):
    frames = np.random.default_rng(0).integers(0, 256, (7, 64, 64, 3), dtype=np.uint8)
    text = "Navigate a maze to collect the yellow cheese."
    model = RewardModel(encoder, CosineReward(), text)
    expected = CosineReward()(encoder.encode_images(frames), encoder.encode_text([text])[0])
    got = model.rewards(torch.from_numpy(frames))
    assert got.shape == (7,) and got.dtype == torch.float32
    assert torch.allclose(got, expected, atol=1e-4)
    goal = RewardModel(encoder, GoalImageReward(), frames[2])
    assert goal.rewards(frames)[2].abs() < 1e-3 and (goal.rewards(frames) <= 0).all()


def test_reward_model_fingerprint_follows_encoder_reward_and_target(encoder):
    base = RewardModel(encoder, CosineReward(), "a")
    assert base.fingerprint == RewardModel(encoder, CosineReward(), "a").fingerprint
    assert base.fingerprint != RewardModel(encoder, CosineReward(), "b").fingerprint
    assert base.fingerprint != RewardModel(encoder, CosineReward(10), "a").fingerprint


def test_target_of_the_wrong_kind_fails_clearly(encoder):
    with pytest.raises(EncoderError, match="needs a text target"):
        RewardModel(encoder, CosineReward(), np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(EncoderError, match="needs a goal frame"):
        RewardModel(encoder, GoalImageReward(), "a text")
