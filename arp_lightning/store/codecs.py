"""How the store's values are encoded on disk: names, the action space, attributes, chunks.

Shared by the writer, the reader and the side files, so the three agree on the format.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from arp_lightning.errors import StoreError

SCHEMA_VERSION = 1
STEP_KEYS = ("frames", "actions", "env_rewards", "terminated", "truncated")
# optional: the action the expert meant where it executed a deliberate mistake (DART's label)
INTENDED_ACTIONS = "intended_actions"
EPISODE_KEYS = ("offsets", "length", "success", "level_seed")
ROOT_ATTRS = ("schema_version", "env_id", "instruction", "action_space", "frame_shape")
STEP_GROUPS = ("labels", "features")  # per-step items that later stages add
VIEWS_GROUP = "views"  # extra camera views: views/<name>/frames, views/<name>/final_frames
FRAME_CHUNK = 16
CHUNK_BYTES = 1 << 16  # per-step item chunks (features, patch tokens)


def view_keys(name: str) -> tuple[str, str]:
    """The datasets of extra view ``name``: its per-step frames and its final frames."""
    return f"{VIEWS_GROUP}/{name}/frames", f"{VIEWS_GROUP}/{name}/final_frames"


def action_space_to_json(space: Any) -> str:
    """Serialize a Gymnasium ``Discrete`` or ``Box`` action space for the store's attrs."""
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return json.dumps({"type": "Discrete", "n": int(space.n), "start": int(space.start)})
    if isinstance(space, spaces.Box):
        return json.dumps(
            {
                "type": "Box",
                "low": space.low.tolist(),
                "high": space.high.tolist(),
                "shape": list(space.shape),
            }
        )
    raise StoreError(f"action space {space} is not Discrete or Box")


def action_space_from_json(text: str) -> Any:
    from gymnasium import spaces

    d = json.loads(text)
    if d["type"] == "Discrete":
        return spaces.Discrete(d["n"], start=d["start"])
    return spaces.Box(np.array(d["low"], np.float32), np.array(d["high"], np.float32))


def encode_attr(value: Any) -> Any:
    """An HDF5 attribute value: mappings and sequences as JSON, the rest as they are."""
    return json.dumps(value) if isinstance(value, (dict, list, tuple)) else value


def step_chunks(values: np.ndarray) -> tuple[int, ...] | bool:
    """HDF5 chunks of whole steps, about 64 KiB each, for per-step items of more than one
    value (patch tokens, embeddings): a training window reads a chunk or two, never a
    slice across many; one-value steps get h5py's own choice."""
    row = values[0].nbytes if len(values) else 0
    if values.ndim < 2 or row == 0:
        return True
    return (max(1, min(len(values), CHUNK_BYTES // row)), *values.shape[1:])
