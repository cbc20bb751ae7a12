"""An RL expert: a PPO agent's sampled actions, as the paper's Procgen demonstrations are.

The paper's demonstrators are RL agents whose rollouts are sampled (section 4.1): the
action is drawn from the policy, so it is not a function of the frame and a
return-to-go says something the frame does not. ``ppo`` loads a stable-baselines3 PPO
checkpoint (``arp train-expert`` writes ``<out_dir>/last.zip``) once and, on the
observation the env returned (:meth:`~arp_lightning.expert.Expert.observe`), samples the
next action from the policy's action distribution with a generator seeded by the level, so
a level's demonstration replays given the same checkpoint. ``deterministic: true`` plays
the most probable action instead.

    expert: {name: ppo, checkpoint: runs/experts/ppo/maze_i/last.zip, deterministic: false}
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.vec_env import VecTransposeImage

from arp_lightning.expert import Expert
from arp_lightning.registry import EXPERTS

STREAM = 31  # seeds the sampled actions apart from other per-level draws


def policy_space(space: gymnasium.Space) -> gymnasium.Space:
    """``space`` as an SB3 policy sees it: SB3 trains on image frames channel-first."""
    if is_image_space(space) and not is_image_space_channels_first(space):
        return VecTransposeImage.transpose_space(space)
    return space


@EXPERTS.register("ppo")
class PPOExpert(Expert):
    """Samples a PPO agent's (stable-baselines3 checkpoint) action from each observation."""

    def __init__(self, checkpoint: str, deterministic: bool = False) -> None:
        self.checkpoint = checkpoint
        self.deterministic = deterministic
        self.rng = np.random.default_rng(STREAM)
        self.observation: Any = None

    @functools.cached_property
    def model(self) -> PPO:
        """The checkpoint's agent, loaded at the first episode: naming the expert (an
        experiment's plan, before ``arp train-expert`` has run) needs no file."""
        if not Path(self.checkpoint).is_file():
            raise FileNotFoundError(f"ppo: checkpoint: no file '{self.checkpoint}' (arp "
                                    "train-expert writes <out_dir>/last.zip)")
        model = PPO.load(self.checkpoint, device="cpu")
        if not isinstance(model.action_space, gymnasium.spaces.Discrete):
            raise ValueError(f"ppo: checkpoint: '{self.checkpoint}' acts in a "
                             f"{type(model.action_space).__name__} space; the ppo expert "
                             "samples Discrete actions")
        return model

    def reset(self, env: gymnasium.Env) -> None:
        if policy_space(env.observation_space) != self.model.observation_space:
            raise ValueError(f"ppo: checkpoint '{self.checkpoint}' takes observations "
                             f"{self.model.observation_space} (channels first), {env.spec.id} "
                             f"gives {env.observation_space}")
        self.rng = np.random.default_rng((STREAM, int(env.unwrapped.level_seed)))

    def observe(self, observation: Any) -> None:
        self.observation = observation

    def act(self, env: gymnasium.Env) -> int:
        probabilities = self.action_probabilities(self.observation)
        if self.deterministic:
            return int(np.argmax(probabilities))
        return int(self.rng.choice(len(probabilities), p=probabilities))

    @torch.no_grad()
    def action_probabilities(self, observation: Any) -> np.ndarray:
        """pi(a | o) of the policy for one observation, as float64 that sum to 1."""
        batch, _ = self.model.policy.obs_to_tensor(observation)
        distribution = self.model.policy.get_distribution(batch).distribution
        probabilities = distribution.probs[0].double().numpy()
        return probabilities / probabilities.sum()
