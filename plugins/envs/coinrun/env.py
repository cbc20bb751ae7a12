"""Gymnasium environments of CoinRun: :class:`CoinRunEnv` and the batched :class:`CoinRunVectorEnv`.

Both run :class:`~arp_lightning_plugins.envs.coinrun.game.CoinRunGame` through
:mod:`arp_lightning_plugins.envs.batched_env` (Procgen-style levels,
``reset(options={"level": seed})``, ``info`` with ``level_seed``, ``success`` and
``goal_distance``); the level seed fixes layout, goal and theme.
"""

from __future__ import annotations

from arp_lightning_plugins.envs.batched_env import BatchedGameEnv, BatchedGameVectorEnv, GameSpec
from arp_lightning_plugins.envs.coinrun.game import CoinRunGame
from arp_lightning_plugins.envs.coinrun.levels import Level
from arp_lightning_plugins.envs.coinrun.physics import NUM_ACTIONS, State
from arp_lightning_plugins.envs.coinrun.variant import COINRUN_VARIANTS

MIN_FRAME_SIZE = 16

COINRUN = GameSpec(
    name="coinrun",
    variants=COINRUN_VARIANTS,
    core=CoinRunGame,
    num_actions=NUM_ACTIONS,
    default_variant="coinrun_train",
    min_frame_size=lambda variant: MIN_FRAME_SIZE,
)


class CoinRunEnv(BatchedGameEnv):
    """A runner heading right past chasms, saws and enemies to the goal object; RGB frames."""

    game = COINRUN

    @property
    def level(self) -> Level:
        """The current level (layout, hazards, goal): what the exact expert reads."""
        return self._core.level(0)

    @property
    def agent_state(self) -> State:
        """The agent's ``(x, y, vy, t)`` as scalars (t: steps since reset)."""
        s = self._core.state
        return State(*(int(getattr(s, k)[0]) for k in ("x", "y", "vy", "t")))


class CoinRunVectorEnv(BatchedGameVectorEnv):
    """``num_envs`` CoinRun episodes stepped and rendered together; equal to as many
    :class:`CoinRunEnv`."""

    game = COINRUN
