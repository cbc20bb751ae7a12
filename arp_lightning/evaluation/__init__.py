"""Rollouts, expert-normalized scores and cycle-consistency (the ``arp evaluate`` and
``arp cycle`` stages are in :mod:`arp_lightning.stages.evaluate`)."""
