"""Built-in experts plugins."""

from arp_lightning.registry import EXPERTS
from arp_lightning_plugins.experts import boltzmann, coinrun, epsilon_greedy, maze  # noqa: F401

EXPERTS.register_lazy(
    "pickup_cup_script", "arp_lightning_plugins.experts.pickup_cup",
    "Scripted keypoints from the exact state: above the red cup, descend, close, lift.",
)
EXPERTS.register_lazy(
    "ppo", "arp_lightning_plugins.experts.ppo",
    "Samples a PPO agent's (stable-baselines3 checkpoint) action from each observation.",
)
