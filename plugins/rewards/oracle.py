"""The oracle reward: minus the env's own distance to the instructed goal (a diagnostic).

ARP's guidance reaches the policy only through the return-to-go (section 3.2), so the best a
return-conditioned policy can do with any reward is what it does with a perfect one. This
reward reads the privileged ``info["goal_distance"]`` of each frame instead of its pixels:
the mazes' BFS path length from the mouse to the instructed goal, CoinRun's distance from the
runner to the goal object in tiles, Pick Up Cup's gripper-to-target-cup distance in metres.
``arp label`` replays each stored episode for it (:mod:`arp_lightning.replay`) and
``arp evaluate`` reads it from the rollout's env; its labels are normalized as the CLIP
labels are (min shift, returns-to-go, power-of-ten scale). It is never a default, and
reports mark it as a diagnostic: no deployed agent can see the env's state.

    arp label --reward '{name: oracle}' --name oracle ...
"""

from __future__ import annotations

from typing import Any

import torch

from arp_lightning.registry import REWARDS
from arp_lightning.reward import StateReward


def oracle_reward(goal_distance: torch.Tensor) -> torch.Tensor:
    """r_t = -d(o_t), the distance from the agent to the instructed goal at frame o_t."""
    return -goal_distance


@REWARDS.register("oracle")
class OracleReward(StateReward):
    """Minus the env's privileged distance to the instructed goal (diagnostic only)."""

    name = "oracle"
    info_key = "goal_distance"

    def score(self, values: torch.Tensor) -> torch.Tensor:
        return oracle_reward(values)

    def config(self) -> dict[str, Any]:
        return {}
