"""Built-in plugins of arp-lightning, loaded through the ``arp_lightning.plugins`` entry point.

Each subpackage imports its modules, whose decorators fill the registries.
"""

from arp_lightning_plugins import encoders, envs, experts, policies, rewards  # noqa: F401
