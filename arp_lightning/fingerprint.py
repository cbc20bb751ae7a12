"""Fingerprints: short digests of what determines a result, so that a stage whose inputs have
not changed is skipped and a ledger record is matched to the settings that made it.

:func:`fingerprint` is the one digest of settings (canonical JSON: sorted keys, values JSON
cannot hold, such as paths, as their text); :func:`file_digest` is the digest of a file's
bytes (a config file, a checkpoint).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

DIGITS = 16


def fingerprint(value: Any) -> str:
    """The sha256 of ``value`` as canonical JSON, its first :data:`DIGITS` hex digits."""
    text = json.dumps(value, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:DIGITS]


def file_digest(path: str | Path) -> str:
    """The sha256 of the file's bytes, its first :data:`DIGITS` hex digits."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:DIGITS]
