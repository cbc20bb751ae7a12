"""Built-in policy observation encoders, imported on first use (they load torch)."""

from arp_lightning.registry import POLICIES

POLICIES.register_lazy(
    "frozen_features", "arp_lightning_plugins.policies.frozen_features",
    "Frozen encoder image features (computed or cached in the store) through a trainable adapter.",
)
POLICIES.register_lazy(
    "frozen_patch_tokens", "arp_lightning_plugins.policies.frozen_patch_tokens",
    "Frozen encoder patch tokens (computed or cached in the store) through a trainable conv pool.",
)
POLICIES.register_lazy(
    "impala_cnn", "arp_lightning_plugins.policies.impala_cnn",
    "IMPALA-style trainable CNN on stacked RGB frames.",
)
