"""The encoder outputs ``arp label`` caches beside the labels, for policies that read them
instead of frames (:class:`Caches`): image embeddings, patch tokens, and the patch tokens of
augmented copies of the training frames.

With ``augment_patch_tokens`` the training store gets the patch tokens of ``augment_copies``
augmented copies of its frames (CoinRun's colour jitter and rotation, appendix A), so a
policy trains on the paper's augmentation without running the frozen encoder at every step
(:func:`augmented_patch_tokens`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from arp_lightning.data.datamodule import Augmentation
from arp_lightning.encoder import patch_key
from arp_lightning.fingerprint import fingerprint
from arp_lightning.store import TrajectoryStore, write_step_group
from arp_lightning.store.sidefiles import check_name

FEATURE_DTYPES = {"float32": np.float32, "float16": np.float16}


@dataclass(frozen=True)
class Caches:
    """Encoder outputs cached beside the labels, for policies that read them instead of
    frames.

    Args:
        features: cache the image embeddings as ``features/<features>``.
        features_dtype: float32 or float16 for the cached features.
        patch_tokens: cache the vision tower's last-block patch tokens [h, w, C] per step
            (float16) as ``features/<patch_tokens>``: the spatial view of the frame that the
            ``frozen_patch_tokens`` policy reads.
        augment_patch_tokens: the training store also gets the patch tokens of
            ``augment_copies`` augmented copies of its frames as
            ``features/<patch_tokens>_augmented`` [N, copies, h, w, C]; the arguments of
            :class:`~arp_lightning.data.datamodule.Augmentation`, which must equal the
            DataModule's ``augment`` that reads them.
        augment_copies: how many augmented copies of each training frame.
    """

    features: str | None = None
    features_dtype: str = "float32"
    patch_tokens: str | None = None
    augment_patch_tokens: dict[str, float] | None = None
    augment_copies: int = 4

    def names(self) -> dict[str, str]:
        """Cache name per kind of output (``embedding``, ``patches``) asked for."""
        return {kind: cache for kind, cache in (("embedding", self.features),
                                                ("patches", self.patch_tokens)) if cache}

    def augmentation(self) -> Augmentation | None:
        """The checked settings: the augmentation of the copies, None without copies."""
        if self.features_dtype not in FEATURE_DTYPES:
            raise ValueError(f"caches.features_dtype: expected one of {sorted(FEATURE_DTYPES)}")
        for field, value in (("features", self.features), ("patch_tokens", self.patch_tokens)):
            if value is not None:
                check_name("features", value, f"caches.{field}")
        if self.features is not None and self.features == self.patch_tokens:
            raise ValueError(f"caches.patch_tokens: '{self.patch_tokens}' is also the features "
                             "name; give the two caches different names")
        if self.augment_patch_tokens is None:
            return None
        if self.patch_tokens is None:
            raise ValueError("caches.augment_patch_tokens: give caches.patch_tokens too (the "
                             "augmented copies are stored beside them, as "
                             "<patch_tokens>_augmented)")
        if self.augment_copies < 1:
            raise ValueError(f"caches.augment_copies: expected >= 1, got {self.augment_copies}")
        try:
            return Augmentation(**self.augment_patch_tokens)
        except TypeError as err:
            raise ValueError(f"caches.augment_patch_tokens: {err}") from None



NO_CACHES = Caches()


def augmentation_generator(episode: int, copy: int, copies: int) -> torch.Generator:
    """The generator of copy ``copy`` of one episode's augmentation: its draws depend on
    nothing but the two indices, so a rerun, or a chunk that cuts the episode, draws the same."""
    return torch.Generator().manual_seed(episode * copies + copy)


def augmented_patch_tokens(
    store: TrajectoryStore, encoder, augment: Augmentation, copies: int, batch_size: int,
    progress: tqdm,
) -> np.ndarray:
    """Patch tokens [N, copies, h, w, C] (float16) of ``copies`` augmented copies of every
    frame of ``store`` (paper appendix A: CoinRun's policies see colour-jittered, slightly
    rotated frames through the frozen encoder).

    Copy k of episode e is one draw of the augmentation applied to all of e's frames, as an
    online draw per window is (a window lies inside one episode); a training window then
    reads one of the copies (:class:`~arp_lightning.data.datamodule.TrajectoryWindows`).
    At the ``learn`` scale's 1.5 epochs an online run draws about 1.5 times per window, so
    4 copies keep as much variety for a fraction of the encoder passes.
    """
    tokens_of = encoder.patch_encoder
    key = patch_key(tokens_of.fingerprint)
    chunk = aligned_batch(batch_size, tokens_of.batch_size)
    out: np.ndarray | None = None
    for start, frames in store.iter_frames(chunk):  # each chunk read once, for every copy
        episodes = store.episode_of_step[start : start + len(frames)]
        cuts = np.flatnonzero(np.diff(episodes)) + 1
        parts = list(zip(np.split(frames, cuts), np.split(episodes, cuts), strict=True))
        for copy in range(copies):
            augmented = torch.cat([
                augment(torch.from_numpy(part), augmentation_generator(int(e[0]), copy, copies))
                for part, e in parts])
            tokens = tokens_of.encode_images_with_bases(augmented, True)[key]
            if out is None:
                out = np.empty((store.num_steps, copies, *tokens.shape[1:]), np.float16)
            out[start : start + len(frames), copy] = tokens.cpu().numpy()
            progress.update(len(frames))
    return out


def aligned_batch(batch_size: int, encoder_batch: int) -> int:
    """The frames to read at a time: ``batch_size`` rounded down to a multiple of the
    encoder's batch (at least one)."""
    return encoder_batch * max(1, batch_size // encoder_batch)


def write_augmented_patch_tokens(
    store: TrajectoryStore, encoder, augment: Augmentation, copies: int, batch_size: int,
    force: bool, name: str, base_attrs: dict[str, Any],
) -> None:
    """:func:`augmented_patch_tokens` as ``features/<name>``, unless its fingerprint (the
    patch tokens', the augmentation's and the number of copies) already matches."""
    drawn = {"augment": augment.record(), "copies": copies}
    attrs = {**base_attrs, **drawn, "kind": "augmented patches",
             "fingerprint": fingerprint([base_attrs["fingerprint"], drawn])}
    if not force and (store.current_attrs("features", name).get("fingerprint")
                      == attrs["fingerprint"]):
        return
    with tqdm(total=copies * store.num_steps, desc="arp label: augmented copies",
              unit="frame") as progress:
        tokens = augmented_patch_tokens(store, encoder, augment, copies, batch_size, progress)
    write_step_group(store.path, "features", name, tokens, attrs)
