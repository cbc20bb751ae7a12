"""The shipped mini-CLIP: small, safe to load, the default, and the weights the bench measured."""

import json
import logging

import gymnasium
import numpy as np
import pytest
import torch
from safetensors.torch import load_file
from torchmetrics.functional import spearman_corrcoef

from arp_lightning import assets
from arp_lightning.corpus import topdown
from arp_lightning.corpus.scene import SceneObject
from arp_lightning.encoder import build_encoder
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning_plugins.encoders.mini_clip import SHIPPED_CHECKPOINT, SHIPPED_RECORD

# bench/bench_reward_map.py: the reward of arp/MazeI-test-v0 level 100000's first frame
# (the default: v4's agent-centred embedding, plugins/encoders/mini_clip.py AGENT_CENTRED)
GOLDEN_REWARD = 25.8423


def test_the_shipped_weights_are_small_and_load_without_pickle():
    assert SHIPPED_CHECKPOINT.stat().st_size <= 25 * 2**20
    state = load_file(SHIPPED_CHECKPOINT)
    assert all(v.dtype == torch.float32 for v in state.values())
    assert "visual.conv1.weight" in state and "token_embedding.weight" in state
    assert {"agent_locator.weight", "agent_locator.bias"} <= set(state)  # the locating head


def test_the_default_encoder_is_the_shipped_one_with_its_recorded_fingerprint():
    record = json.loads(SHIPPED_RECORD.read_text())
    # the record's fingerprint is of the weights with the global embedding, as exported
    encoder = build_encoder({"name": "mini_clip", "agent_centred": None})
    assert encoder.fingerprint == record["fingerprint"]
    assert build_encoder({"name": "mini_clip"}).agent_centred is not None  # the default
    assert record["weights"] == SHIPPED_CHECKPOINT.name
    assert record["bytes"] == SHIPPED_CHECKPOINT.stat().st_size
    assert record["config"]["encoder"]["name"] == "mini_clip" and record["steps"] > 1000
    random = build_encoder({"name": "mini_clip", "checkpoint": None})
    assert random.fingerprint != encoder.fingerprint


def test_building_the_shipped_encoder_logs_its_weights_and_claims_no_random_ones(caplog):
    with caplog.at_level(logging.INFO):
        encoder = build_encoder({"name": "mini_clip"})
    lines = [r.getMessage() for r in caplog.records]
    assert not [line for line in lines if "random" in line], lines
    weights = [line for line in lines if str(SHIPPED_CHECKPOINT) in line]
    assert len(weights) == 1 and f"fingerprint {encoder.fingerprint}" in weights[0], lines
    caplog.clear()
    with caplog.at_level(logging.INFO):
        build_encoder({"name": "mini_clip", "checkpoint": None, "seed": 3})
    assert any("random weights (seed 3)" in r.getMessage() for r in caplog.records)


def test_the_shipped_weights_give_the_reward_the_bench_reports():
    env = gymnasium.make("arp/MazeI-test-v0")
    frame, _ = env.reset(options={"level": 100000})
    model = RewardModel(build_encoder({"name": "mini_clip"}),
                        build_reward({"name": "cosine", "scale": 100.0}),
                        env.unwrapped.instruction)
    assert float(model.rewards(frame[None])[0]) == pytest.approx(GOLDEN_REWARD, abs=1e-3)


def test_the_shipped_agent_centred_reward_rises_as_the_mouse_nears_the_cheese():
    """A hand-drawn open room: the mouse walks from the bottom-left corner to beside the
    cheese in the top-right one. The shipped weights' agent-centred reward rises along the
    walk (the global embedding's need not: it sees the same room every step)."""
    theme = assets.sample_theme(np.random.default_rng(0))
    layout = topdown.Layout(np.zeros((8, 8), bool), (SceneObject("cheese", "yellow", (0, 7)),),
                            theme)
    walk = [(7, c) for c in range(8)] + [(r, 7) for r in range(6, 0, -1)]
    frames = np.stack([topdown.draw(layout, cell, 64) for cell in walk])
    encoder = build_encoder({"name": "mini_clip", "agent_centred": {"width": 2, "weight": 1.0}})
    model = RewardModel(encoder, build_reward({"name": "cosine", "scale": 100.0}),
                        "collect the yellow cheese")
    rewards = model.rewards(frames)
    assert float(spearman_corrcoef(rewards, torch.arange(len(walk)).float())) > 0.7
    assert float(rewards[-1] - rewards[0]) > 3.0
