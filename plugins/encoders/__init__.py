"""Built-in encoder plugins, imported on first use (they load torch and open_clip)."""

from arp_lightning.registry import ENCODERS

ENCODERS.register_lazy(
    "open_clip", "arp_lightning_plugins.encoders.openclip",
    "Any open_clip model with a pretrained tag, a local checkpoint path, or random weights.",
)
ENCODERS.register_lazy(
    "mini_clip", "arp_lightning_plugins.encoders.mini_clip",
    "The project-pretrained mini-CLIP (64x64 ViT + small text transformer).",
)
ENCODERS.register_lazy(
    "adapter", "arp_lightning_plugins.encoders.adapter",
    "A fine-tuned CLIP-Adapter checkpoint over its frozen base encoder (ARP-DT+).",
)
