"""The pipeline's stages, each an ``arp <command>`` (registered with
:func:`arp_lightning.registry.stage`): collect, label, evaluate and cycle, reward-map, report."""
