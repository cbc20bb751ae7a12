"""``arp label``: multimodal rewards and returns-to-go for every step of a store (section 3.1).

For each frame o_t of every demonstration, r_t = s(f_vis(o_t), f_txt(x)) through
:class:`~arp_lightning.encoder.RewardModel` (the path online evaluation uses too), then
R_t = sum_{i >= t} gamma^(i - t) (r_i - m) / scale, where m is the training store's minimum
reward when ``subtract_min`` (as the public code does, so returns fall monotonically along
an episode) and ``scale`` a power of ten that brings the training returns into [0, 1]
(or the configured value). Both are recorded, so at deployment R_{t+1} = R_t - (r_t - m) / scale.

The first store is the training split: m and the scale come from it and apply to all.
Each store gets ``labels/<name>/{reward, return}`` (and ``features/<features>`` if asked)
as side files beside it (``<split>.labels/<name>.h5``, :mod:`arp_lightning.store.sidefiles`),
each written whole under a temporary name and renamed: the store itself is never written,
and a kill at any moment leaves every finished file as it was. A store whose label
fingerprint already matches is skipped, and one whose reward fingerprint matches reuses its
stored rewards without running the encoder. The stores are locked for the whole run, before
any work: a second ``arp label``, or one beside a fit reading the stores, stops at once
naming the other command.

With ``augment_patch_tokens`` the training store also gets the patch tokens of
``augment_copies`` augmented copies of its frames (CoinRun's colour jitter and rotation,
appendix A), so a policy trains on the paper's augmentation without running the frozen
encoder at every step (:func:`augmented_patch_tokens`).

The values do not depend on what an earlier, killed run did: the encoder sees the frames
in batches aligned to absolute frame indices (``[k B, (k + 1) B)`` for its batch size B),
through the same pass whichever caches are still to write, so a rerun gives the same bits.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from arp_lightning.data.datamodule import Augmentation, augmented_features_name
from arp_lightning.encoder import RewardModel, build_encoder, build_reward, patch_key
from arp_lightning.errors import check_checkpoint_field
from arp_lightning.registry import stage
from arp_lightning.returns import auto_return_scale, min_normalized, returns_to_go
from arp_lightning.store import StoreLock, TrajectoryStore, write_step_group
from arp_lightning.store.sidefiles import check_name

FEATURE_DTYPES = {"float32": np.float32, "float16": np.float16}
DEFAULT_ENCODER = {"name": "mini_clip"}
DEFAULT_REWARD = {"name": "cosine", "scale": 100.0}


def _digest(*parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


def compute_rewards(
    store: TrajectoryStore, model: RewardModel, batch_size: int, progress: tqdm,
    patches: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Rewards [N], image embeddings [N, D] and, with ``patches``, the vision tower's patch
    tokens [N, h, w, C] of every step (one pass for all), reading ``batch_size`` frames at a
    time rounded to a multiple of the encoder's batch size, so its batches always start at
    the same absolute frame indices.

    Image rewards without a fixed target use each episode's final frame as its goal.
    """
    chunk = aligned_batch(batch_size, model.encoder.batch_size)
    goals = None
    if model.reward.target == "image" and model.target is None:
        finals = store.read("final_frames")
        goal_emb = torch.cat([
            model.embed(finals[a : a + chunk]) for a in range(0, len(finals), chunk)
        ])
        goals = goal_emb[store.episode_of_step]
    own, tokens_key = model.encoder.fingerprint, patch_key(model.encoder.patch_encoder.fingerprint)
    rewards, features, tokens = [], [], []
    for start, frames in store.iter_frames(chunk):
        out = model.embed_with_bases(frames, patches)
        target = goals[start : start + len(frames)] if goals is not None else None
        rewards.append(model.rewards_from_embeddings(out[own], target).cpu().numpy())
        features.append(out[own].cpu().numpy())
        if patches:
            tokens.append(out[tokens_key].cpu().numpy().astype(np.float16))
        progress.update(len(frames))
    return (np.concatenate(rewards).astype(np.float32), np.concatenate(features),
            np.concatenate(tokens) if patches else None)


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
             "fingerprint": _digest(base_attrs["fingerprint"], drawn)}
    if not force and (store.current_attrs("features", name).get("fingerprint")
                      == attrs["fingerprint"]):
        return
    with tqdm(total=copies * store.num_steps, desc="arp label: augmented copies",
              unit="frame") as progress:
        tokens = augmented_patch_tokens(store, encoder, augment, copies, batch_size, progress)
    write_step_group(store.path, "features", name, tokens, attrs)


@stage("label")
def label(
    stores: list[str],
    name: str = "arp",
    encoder: dict[str, Any] | None = None,
    reward: dict[str, Any] | None = None,
    instruction: str | None = None,
    gamma: float = 1.0,
    subtract_min: bool = True,
    return_scale: float | None = None,
    features: str | None = None,
    features_dtype: str = "float32",
    patch_tokens: str | None = None,
    augment_patch_tokens: dict[str, float] | None = None,
    augment_copies: int = 4,
    batch_size: int = 256,
    force: bool = False,
    report_dir: str | None = None,
    plot_episodes: int = 3,
) -> None:
    """Label stores with multimodal rewards and returns-to-go (first store: training split).

    Args:
        stores: store files; the first is the training split (its minimum reward and return
            scale apply to all).
        name: the label is written to ``labels/<name>``.
        encoder: encoder spec (default ``{name: mini_clip}``, the project-pretrained one).
        reward: reward spec (default ``{name: cosine, scale: 100}``).
        instruction: the text target; default the store's own instruction. A different text
            here is the paper's random-text ablation.
        gamma: discount of the return-to-go (1 in the paper).
        subtract_min: subtract the training store's minimum reward before summing.
        return_scale: divide returns by this; null picks a power of ten (recorded).
        features: also cache the image embeddings as ``features/<features>``.
        features_dtype: float32 or float16 for the cached features.
        patch_tokens: also cache the vision tower's last-block patch tokens [h, w, C] per
            step (float16) as ``features/<patch_tokens>``: the spatial view of the frame
            that the ``frozen_patch_tokens`` policy reads.
        augment_patch_tokens: the training store also gets the patch tokens of
            ``augment_copies`` augmented copies of its frames as
            ``features/<patch_tokens>_augmented`` [N, copies, h, w, C]; the arguments of
            :class:`~arp_lightning.data.datamodule.Augmentation`, which must equal the
            DataModule's ``augment`` that reads them.
        augment_copies: how many augmented copies of each training frame.
        batch_size: frames read from a store at a time, rounded down to a multiple of the
            encoder's own batch size (which alone decides the values).
        force: recompute even when the fingerprints match.
        report_dir: write reward-curve PNGs, TensorBoard figures and the reward-quality
            Spearman correlations (``reward_quality.json``, see
            :mod:`arp_lightning.reward_curves`) here.
        plot_episodes: episodes per store in the reward-curve figures.
    """
    if not stores:
        raise ValueError("stores: give at least one store file (the first is the training split)")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma: expected 0 < gamma <= 1, got {gamma}")
    if return_scale is not None and return_scale <= 0:
        raise ValueError(f"return_scale: expected a positive number or null, got {return_scale}")
    if features_dtype not in FEATURE_DTYPES:
        raise ValueError(f"features_dtype: expected one of {sorted(FEATURE_DTYPES)}")
    for group, field, value in (("labels", "name", name), ("features", "features", features),
                                ("features", "patch_tokens", patch_tokens)):
        if value is not None:
            check_name(group, value, field)
    if augment_patch_tokens is not None:
        if patch_tokens is None:
            raise ValueError("augment_patch_tokens: give patch_tokens too (the augmented copies "
                             "are stored beside them, as <patch_tokens>_augmented)")
        if augment_copies < 1:
            raise ValueError(f"augment_copies: expected >= 1, got {augment_copies}")
        try:
            augment = Augmentation(**augment_patch_tokens)
        except TypeError as err:
            raise ValueError(f"augment_patch_tokens: {err}") from None
    encoder_spec = dict(encoder or DEFAULT_ENCODER)
    check_checkpoint_field(encoder_spec, "encoder")
    with StoreLock(stores, exclusive=True):  # before any work: one line if in use
        reward_spec = dict(reward or DEFAULT_REWARD)
        opened = [TrajectoryStore(p) for p in stores]
        enc = build_encoder(encoder_spec)
        rew = build_reward(reward_spec)

        def target_of(store: TrajectoryStore) -> str | None:
            return (instruction or store.instruction) if rew.target == "text" else None

        def reward_fingerprint(store: TrajectoryStore) -> str:
            model = RewardModel(enc, rew, target_of(store))
            return _digest(model.fingerprint, store.fingerprint)

        caches = {kind: cache for kind, cache in (("embedding", features),
                                                    ("patches", patch_tokens)) if cache}
        if len(set(caches.values())) < len(caches):
            raise ValueError(f"patch_tokens: '{patch_tokens}' is also the features name; "
                             "give the two caches different names")
        dtypes = {"embedding": features_dtype, "patches": "float16"}
        made_by = {"embedding": enc, "patches": enc.patch_encoder}

        def cache_attrs(kind: str, store: TrajectoryStore) -> dict[str, Any]:
            source = made_by[kind]
            return {"fingerprint": _digest(source.fingerprint, kind, dtypes[kind],
                                           store.fingerprint),
                    "kind": kind, "encoder": encoder_spec,
                    "encoder_fingerprint": source.fingerprint}

        rewards: list[np.ndarray | None] = []
        todo = []
        for store in opened:
            old = store.current_attrs("labels", name)
            reusable = not force and old.get("reward_fingerprint") == reward_fingerprint(store)
            stale = {kind for kind, cache in caches.items()
                     if force or store.current_attrs("features", cache).get("fingerprint")
                     != cache_attrs(kind, store)["fingerprint"]}
            rewards.append(store.read(f"labels/{name}/reward") if reusable else None)
            if not reusable or stale:
                todo.append((len(rewards) - 1, stale))
        with tqdm(total=sum(opened[i].num_steps for i, _ in todo), desc="arp label", unit="frame",
                  disable=not todo) as progress:
            for i, stale in todo:
                store = opened[i]
                progress.set_postfix_str(Path(store.path).name)
                model = RewardModel(enc, rew, target_of(store))
                r, emb, tokens = compute_rewards(store, model, batch_size, progress,
                                                 patches="patches" in caches)
                rewards[i] = r
                values = {"embedding": emb.astype(FEATURE_DTYPES[features_dtype]),
                          "patches": tokens}
                for kind in sorted(stale):
                    write_step_group(store.path, "features", caches[kind], values[kind],
                                     cache_attrs(kind, store))
        train = opened[0]
        if augment_patch_tokens is not None:
            write_augmented_patch_tokens(train, enc, augment, augment_copies, batch_size, force,
                                         augmented_features_name(patch_tokens),
                                         cache_attrs("patches", train))
        offset = float(rewards[0].min()) if subtract_min else 0.0
        scale = return_scale or auto_return_scale(
            returns_to_go(min_normalized(rewards[0], offset), train.offsets, gamma)
        )
        for store, r in zip(opened, rewards, strict=True):
            attrs = {
                "reward_fingerprint": reward_fingerprint(store),
                "encoder": encoder_spec,
                "encoder_fingerprint": enc.fingerprint,
                "reward": reward_spec,
                "instruction": target_of(store) or "goal: each episode's final frame",
                "gamma": gamma,
                "subtract_min": subtract_min,
                "reward_offset": offset,
                "return_scale": scale,
                "train_store": str(train.path),
            }
            attrs["fingerprint"] = _digest(attrs)
            old = store.current_attrs("labels", name)
            written = force or old.get("fingerprint") != attrs["fingerprint"]
            if written:
                returns = returns_to_go(min_normalized(r, offset), store.offsets, gamma) / scale
                write_step_group(store.path, "labels", name,
                                 {"reward": r, "return": returns}, attrs)
            print(f"arp label: {store.path}: labels/{name} "
                  f"{'written' if written else 'up to date, skipped'}")
        if report_dir is not None:
            from arp_lightning.reward_curves import write_reward_report

            write_reward_report([TrajectoryStore(p) for p in stores], name, report_dir,
                                plot_episodes)

