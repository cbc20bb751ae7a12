"""A stochastic expert: another expert's action, or with probability epsilon a random one.

The paper's Procgen demonstrations come from PPG agents (section 4.1: trained for 200M steps,
then 500 / 1000 rollouts), whose actions are sampled: some steps are not the best move, and
the episodes that hold them run longer. The shipped planners are deterministic, so their
action is a function of the frame and the return-to-go carries nothing the frame does not
(bench/RESULTS.md, "The policies do not read their return"). ``epsilon_greedy`` plays the
wrapped expert's action with probability 1 - epsilon and a uniformly random one otherwise,
drawn from a stream of the level's seed (a level's demonstration replays); the expert plans
on from wherever the random moves leave it.

    expert: {name: epsilon_greedy, expert: maze_bfs, epsilon: 0.2}
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from arp_lightning.expert import Expert
from arp_lightning.registry import EXPERTS

STREAM = 29  # seeds the random moves apart from other per-level draws


def random_action(space: gymnasium.Space, rng: np.random.Generator) -> Any:
    """A uniformly random action of a Discrete or Box space, from ``rng``."""
    if isinstance(space, gymnasium.spaces.Discrete):
        return int(space.start + rng.integers(space.n))
    if isinstance(space, gymnasium.spaces.Box):
        return rng.uniform(space.low, space.high).astype(space.dtype)
    raise ValueError(f"epsilon_greedy: random actions of a {type(space).__name__} space are "
                     "not defined (Discrete or Box)")


@EXPERTS.register("epsilon_greedy")
class EpsilonGreedyExpert(Expert):
    """``expert``'s action with probability 1 - ``epsilon``, else a uniformly random one."""

    def __init__(self, expert: str | dict[str, Any] = "maze_bfs", epsilon: float = 0.2) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon_greedy: epsilon must be in [0, 1], got {epsilon}")
        self.expert: Expert = EXPERTS.build(expert)
        self.drives = self.expert.drives
        self.epsilon = epsilon
        self.rng = np.random.default_rng(STREAM)

    def reset(self, env: gymnasium.Env) -> None:
        self.expert.reset(env)
        self.rng = np.random.default_rng((STREAM, int(env.unwrapped.level_seed)))

    def act(self, env: gymnasium.Env) -> Any:
        action = self.expert.act(env)  # asked every step: a planner's state stays current
        if self.rng.random() < self.epsilon:
            return random_action(env.action_space, self.rng)
        return action
