"""The shipped mini-CLIP: small, safe to load, the default, and the weights the bench measured."""

import json

import gymnasium
import pytest
import torch
from safetensors.torch import load_file

from arp_lightning.encoder import RewardModel, build_encoder, build_reward
from arp_lightning_plugins.encoders.mini_clip import SHIPPED_CHECKPOINT, SHIPPED_RECORD

# bench/bench_reward_map.py: the reward of arp/MazeI-test-v0 level 100000's first frame
GOLDEN_REWARD = 79.8919


def test_the_shipped_weights_are_small_and_load_without_pickle():
    assert SHIPPED_CHECKPOINT.stat().st_size <= 25 * 2**20
    state = load_file(SHIPPED_CHECKPOINT)
    assert all(v.dtype == torch.float32 for v in state.values())
    assert "visual.conv1.weight" in state and "token_embedding.weight" in state


def test_the_default_encoder_is_the_shipped_one_with_its_recorded_fingerprint():
    record = json.loads(SHIPPED_RECORD.read_text())
    encoder = build_encoder({"name": "mini_clip"})
    assert encoder.fingerprint == record["fingerprint"]
    assert record["weights"] == SHIPPED_CHECKPOINT.name
    assert record["bytes"] == SHIPPED_CHECKPOINT.stat().st_size
    assert record["config"]["encoder"]["name"] == "mini_clip" and record["steps"] > 1000
    random = build_encoder({"name": "mini_clip", "checkpoint": None})
    assert random.fingerprint != encoder.fingerprint


def test_the_shipped_weights_give_the_reward_the_bench_reports():
    env = gymnasium.make("arp/MazeI-test-v0")
    frame, _ = env.reset(options={"level": 100000})
    model = RewardModel(build_encoder({"name": "mini_clip"}),
                        build_reward({"name": "cosine", "scale": 100.0}),
                        env.unwrapped.instruction)
    assert float(model.rewards(frame[None])[0]) == pytest.approx(GOLDEN_REWARD, abs=1e-3)
