"""Built-in reward plugins, imported on first use (they load torch)."""

from arp_lightning.registry import REWARDS

REWARDS.register_lazy(
    "cosine", "arp_lightning_plugins.rewards.cosine",
    "Cosine similarity of image and instruction embeddings, times scale (CLIP's 100).",
)
REWARDS.register_lazy(
    "goal_image", "arp_lightning_plugins.rewards.goal_image",
    "Minus the L2 distance between the image embeddings of the frame and a goal frame.",
)
REWARDS.register_lazy(
    "oracle", "arp_lightning_plugins.rewards.oracle",
    "Diagnostic: minus the env's privileged info['goal_distance'] (labels replay the episodes).",
)
