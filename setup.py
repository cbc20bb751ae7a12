"""The packages the distribution installs and their data; the rest is in setup.cfg.

The core is found by discovery, so a new subpackage ships without a line here. The built-in
plugins live in the repository's plugins/ folder and install and import as
``arp_lightning_plugins``, a name no other distribution claims (a top-level ``plugins``
would). The configs/ folder installs as the data-only package ``arp_lightning_configs``,
where :func:`arp_lightning.configs.resolve_config` finds a ``configs/...`` path. Folders of
data (the configs' subfolders, the mini-CLIP weights) are listed as namespace packages,
which is how setuptools ships a folder of data.
"""

from setuptools import find_namespace_packages, find_packages, setup

PLUGINS = "arp_lightning_plugins"
CONFIGS = "arp_lightning_configs"

setup(
    package_dir={PLUGINS: "plugins", CONFIGS: "configs"},
    packages=[*find_packages(include=["arp_lightning", "arp_lightning.*"]), PLUGINS,
              *(f"{PLUGINS}.{name}" for name in find_packages("plugins")),
              f"{PLUGINS}.encoders.weights", CONFIGS,
              *(f"{CONFIGS}.{name}" for name in find_namespace_packages("configs"))],
    package_data={"": ["*.yaml", "*.json"], f"{PLUGINS}.encoders.weights": ["*.safetensors"]},
)
