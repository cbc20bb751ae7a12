"""Fingerprints: short digests of what determines a result, so that a stage whose inputs have
not changed is skipped and a ledger record is matched to the settings that made it.

:func:`fingerprint` is the one digest of settings: of their :func:`canonical_json` (sorted
keys, values JSON cannot hold, such as paths, as their text), or of bytes as they are (a goal
frame's pixels); :func:`file_digest` is the digest of a file's bytes (a config file, a
checkpoint), read in blocks.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

DIGITS = 16


def canonical_json(value: Any) -> str:
    """``value`` as JSON with sorted keys, values JSON cannot hold as their text: equal
    settings give equal text."""
    return json.dumps(value, sort_keys=True, default=str)


def fingerprint(value: Any) -> str:
    """The sha256 of ``value`` (bytes as they are, anything else as :func:`canonical_json`),
    its first :data:`DIGITS` hex digits."""
    data = value if isinstance(value, bytes) else canonical_json(value).encode()
    return hashlib.sha256(data).hexdigest()[:DIGITS]


def file_digest(path: str | Path) -> str:
    """The sha256 of the file's bytes, its first :data:`DIGITS` hex digits."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:DIGITS]
