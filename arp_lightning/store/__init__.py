"""The trajectory store: one HDF5 file per split holding many expert episodes, written once,
and side files beside it for what later stages compute per step.

Layout (schema version :data:`SCHEMA_VERSION`), N steps over E episodes::

    /                 attrs: schema_version, env_id, instruction, action_space (JSON),
                             frame_shape [H, W, 3], complete, provenance (JSON, optional:
                             what wrote the store, e.g. ``arp collect``'s env_kwargs)
    frames            (N, H, W, 3) uint8   o_t, the observation the action a_t was taken on
    final_frames      (E, H, W, 3) uint8   o_T, the observation after an episode's last action
    actions           (N,) int64 | (N, d) float32
    intended_actions  as actions, optional: what an expert that executes deliberate mistakes
                      meant (DART's labels, what a policy imitates; the executed actions
                      are what the env played)
    env_rewards       (N,) float32
    terminated        (N,) bool
    truncated         (N,) bool
    episodes/offsets  (E + 1,) int64       steps of episode e are offsets[e]:offsets[e + 1]
    episodes/length   (E,) int64
    episodes/success  (E,) bool
    episodes/level_seed (E,) int64
    views/<name>/frames       (N, H, W, 3) uint8   optional: an extra camera view (the wrist
    views/<name>/final_frames (E, H, W, 3) uint8   camera, section 4.2) at the same moments

and beside ``<split>.h5`` (:mod:`~arp_lightning.store.sidefiles`)::

    <split>.labels/<name>.h5     labels/<name>/reward, labels/<name>/return  (N,) float32
    <split>.features/<name>.h5   features/<name>  (N, D) float32 | float16 image embeddings,
                                 or (N, h, w, C) float16 patch tokens (attrs "kind")

each recording the store's fingerprint and, in the item's attributes, what made it. Stores
written before side files hold ``labels/`` and ``features/`` inside; they read the same.
``frames`` is the front view, what the DataModules, ``arp label`` and the reward read; the
views beside it are for multi-view representation learning (MV-MWM, appendix D), and a
store without ``views/`` (every store written before them) has none.

A paper trajectory (o_0, a_0, ..., o_T) of T actions is T steps plus one final frame.

The pieces: :mod:`~arp_lightning.store.lock` (``<store>.lock``, :class:`StoreLock`),
:mod:`~arp_lightning.store.codecs` (names, action space, attributes, chunks),
:mod:`~arp_lightning.store.writer` (:class:`StoreWriter`, :func:`write_step_group`),
:mod:`~arp_lightning.store.reader` (:class:`TrajectoryStore`),
:mod:`~arp_lightning.store.sidefiles` and :mod:`~arp_lightning.atomic` (temporary name,
fsync, rename; a full disk as one line). This module gathers their public names.
"""

from arp_lightning.errors import StoreBusyError, StoreError
from arp_lightning.store.codecs import SCHEMA_VERSION
from arp_lightning.store.lock import StoreLock
from arp_lightning.store.reader import TrajectoryStore, close_readers
from arp_lightning.store.sidefiles import side_file
from arp_lightning.store.writer import StoreWriter, write_step_group

__all__ = ["SCHEMA_VERSION", "StoreBusyError", "StoreError", "StoreLock", "StoreWriter",
           "TrajectoryStore", "close_readers", "side_file", "write_step_group"]
