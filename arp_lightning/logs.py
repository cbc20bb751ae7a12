"""The package's own log lines on the ``arp`` command's stderr and in its jobs' logs.

The modules of ``arp_lightning`` and of its plugins log through :mod:`logging` under their
module names and configure nothing (a library leaves that to the program that uses it).
The ``arp`` command and each job it runs call :func:`show_package_logs`, so the INFO lines
(e.g. which weights an encoder loaded, with their fingerprint) are printed there.
"""

from __future__ import annotations

import logging
import sys

PACKAGE_LOGGERS = ("arp_lightning", "arp_lightning_plugins")


class _CurrentStderr(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a line is logged (a job sends descriptor 2
    to its log; a test captures the stream)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value) -> None:
        pass


def show_package_logs() -> None:
    """Print the package's INFO lines and above on stderr (idempotent)."""
    for name in PACKAGE_LOGGERS:
        logger = logging.getLogger(name)
        logger.setLevel(logging.INFO)
        if not any(isinstance(h, _CurrentStderr) for h in logger.handlers):
            handler = _CurrentStderr()
            handler.setFormatter(logging.Formatter("%(message)s"))
            logger.addHandler(handler)
