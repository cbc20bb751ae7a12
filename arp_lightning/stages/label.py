"""``arp label``: multimodal rewards and returns-to-go for every step of a store (section 3.1).

For each frame o_t of every demonstration, r_t = s(f_vis(o_t), f_txt(x)) through
:class:`~arp_lightning.reward.RewardModel` (the path online evaluation uses too), then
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

Beside the labels it caches the encoder outputs that policies read instead of frames
(:class:`~arp_lightning.stages.label_caches.Caches`): image embeddings, patch tokens, and
the patch tokens of augmented copies of the training frames.

The values do not depend on what an earlier, killed run did: the encoder sees the frames
in batches aligned to absolute frame indices (``[k B, (k + 1) B)`` for its batch size B),
through the same pass whichever caches are still to write, so a rerun gives the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from arp_lightning.data.datamodule import augmented_features_name
from arp_lightning.encoder import Encoder, build_encoder, patch_key
from arp_lightning.errors import check_checkpoint_field
from arp_lightning.fingerprint import fingerprint
from arp_lightning.registry import stage
from arp_lightning.replay import replayed_info
from arp_lightning.returns import normalized_returns, return_normalization
from arp_lightning.reward import (
    AnyRewardModel,
    RewardModel,
    StateRewardModel,
    build_reward,
    reward_model,
)
from arp_lightning.stages.label_caches import (
    FEATURE_DTYPES,
    NO_CACHES,
    Caches,
    aligned_batch,
    write_augmented_patch_tokens,
)
from arp_lightning.store import StoreLock, TrajectoryStore, write_step_group
from arp_lightning.store.sidefiles import check_name

DEFAULT_ENCODER = {"name": "mini_clip"}
DEFAULT_REWARD = {"name": "cosine", "scale": 100.0}


@torch.no_grad()
def compute_rewards(
    store: TrajectoryStore, model: AnyRewardModel, encoder: Encoder, batch_size: int,
    progress: tqdm, patches: bool = False,
) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None]:
    """Rewards [N] (None for a state reward: :func:`state_rewards`), image embeddings
    [N, D] and, with ``patches``, the vision tower's patch tokens [N, h, w, C] of every step
    (one pass for all), reading ``batch_size`` frames at a time rounded to a multiple of the
    encoder's batch size, so its batches always start at the same absolute frame indices.

    Image rewards without a fixed target use each episode's final frame as its goal.
    """
    chunk = aligned_batch(batch_size, encoder.batch_size)
    scores_frames = isinstance(model, RewardModel)
    goals = None
    if scores_frames and model.reward.target == "image" and model.target is None:
        finals = store.read("final_frames")
        goal_emb = torch.cat([
            model.embed(finals[a : a + chunk]) for a in range(0, len(finals), chunk)
        ])
        goals = goal_emb[store.episode_of_step]
    own, tokens_key = encoder.fingerprint, patch_key(encoder.patch_encoder.fingerprint)
    embed = model.embed_with_bases if scores_frames else encoder.encode_images_with_bases
    rewards, features, tokens = [], [], []
    for start, frames in store.iter_frames(chunk):
        out = embed(frames, patches)
        if scores_frames:
            target = goals[start : start + len(frames)] if goals is not None else None
            rewards.append(model.rewards_from_embeddings(out[own], target).cpu().numpy())
        features.append(out[own].cpu().numpy())
        if patches:
            tokens.append(out[tokens_key].cpu().numpy().astype(np.float16))
        progress.update(len(frames))
    return (np.concatenate(rewards).astype(np.float32) if scores_frames else None,
            np.concatenate(features), np.concatenate(tokens) if patches else None)


def state_rewards(store: TrajectoryStore, model: StateRewardModel) -> np.ndarray:
    """A state reward's r_t of every step, from the env's ``info`` of each stored frame
    (the episodes replayed: :func:`~arp_lightning.replay.replayed_info`)."""
    with tqdm(total=store.num_steps, desc="arp label: replaying", unit="frame") as progress:
        values = replayed_info(store, model.reward.info_key, progress=progress.update)
    return model.reward(values).numpy().astype(np.float32)


@dataclass(frozen=True)
class ReturnSettings:
    """How rewards become returns-to-go (section 3.1):
    R_t = sum_{i >= t} gamma^(i - t) (r_i - m) / scale.

    Args:
        gamma: discount of the return-to-go (1 in the paper).
        subtract_min: m = the training store's minimum reward (0 otherwise).
        return_scale: divide returns by this; null picks a power of ten (recorded).
        subtract_max: m = the training store's maximum reward instead (with subtract_min
            false): a diagnostic return that does not count the steps to go.
    """

    gamma: float = 1.0
    subtract_min: bool = True
    return_scale: float | None = None
    subtract_max: bool = False

    def check(self) -> None:
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"returns.gamma: expected 0 < gamma <= 1, got {self.gamma}")
        if self.subtract_min and self.subtract_max:
            raise ValueError("returns: subtract_min and subtract_max exclude each other; set "
                             "subtract_min: false with subtract_max: true")
        if self.return_scale is not None and self.return_scale <= 0:
            raise ValueError("returns.return_scale: expected a positive number or null, got "
                             f"{self.return_scale}")

    def normalization(self, train_rewards: np.ndarray, offsets: np.ndarray) -> tuple[float, float]:
        """m and the scale, from the training store's rewards and episode ``offsets``."""
        return return_normalization(train_rewards, offsets, self.gamma, self.subtract_min,
                                    self.return_scale, self.subtract_max)


@dataclass(frozen=True)
class Labelled:
    """What ``arp label`` made: label ``name`` in every store, with its fingerprint per store
    (the training store's first), and the training store's instruction (the task's text,
    which a policy trained on the label is conditioned on)."""

    name: str
    fingerprints: list[str]
    instruction: str


class Labeller:
    """The encoder and reward of one ``arp label`` run: the rewards of a store, and the
    fingerprints and attributes of what it writes there."""

    def __init__(self, encoder_spec: dict[str, Any], reward_spec: dict[str, Any],
                 instruction: str | None, caches: Caches) -> None:
        self.encoder_spec, self.reward_spec, self.instruction = (encoder_spec, reward_spec,
                                                                 instruction)
        self.encoder, self.reward = build_encoder(encoder_spec), build_reward(reward_spec)
        self.caches = caches.names()
        self.dtypes = {"embedding": caches.features_dtype, "patches": "float16"}

    def target_of(self, store: TrajectoryStore) -> str | None:
        """The instruction (the text target, or the task's for a state reward); None for
        image rewards, whose goal is each episode's final frame."""
        return None if self.reward.target == "image" else (self.instruction or store.instruction)

    def model_for(self, store: TrajectoryStore) -> AnyRewardModel:
        return reward_model(self.encoder, self.reward, self.target_of(store))

    def reward_fingerprint(self, store: TrajectoryStore) -> str:
        return fingerprint([self.model_for(store).fingerprint, store.fingerprint])

    def cache_attrs(self, kind: str, store: TrajectoryStore) -> dict[str, Any]:
        source = self.encoder if kind == "embedding" else self.encoder.patch_encoder
        return {"fingerprint": fingerprint([source.fingerprint, kind, self.dtypes[kind],
                                            store.fingerprint]),
                "kind": kind, "encoder": self.encoder_spec,
                "encoder_fingerprint": source.fingerprint}

    def rewards(self, stores: list[TrajectoryStore], name: str, batch_size: int,
                force: bool) -> list[np.ndarray]:
        """Every store's rewards: those of ``labels/<name>`` where its reward fingerprint
        matches, computed otherwise, in the same pass as the caches that are out of date."""
        rewards: list[np.ndarray | None] = []
        todo = []
        for store in stores:
            old = store.current_attrs("labels", name)
            reusable = not force and old.get("reward_fingerprint") == self.reward_fingerprint(store)
            stale = {kind for kind, cache in self.caches.items()
                     if force or store.current_attrs("features", cache).get("fingerprint")
                     != self.cache_attrs(kind, store)["fingerprint"]}
            rewards.append(store.read(f"labels/{name}/reward") if reusable else None)
            if not reusable or stale:
                todo.append((len(rewards) - 1, stale))
        # a state reward's rewards come from replaying the episodes, not the encoder
        replays = [i for i, _ in todo if rewards[i] is None and self.reward.target == "state"]
        for i in replays:
            rewards[i] = state_rewards(stores[i], self.model_for(stores[i]))
        passes = [(i, stale) for i, stale in todo if stale or i not in replays]
        with tqdm(total=sum(stores[i].num_steps for i, _ in passes), desc="arp label",
                  unit="frame", disable=not passes) as progress:
            for i, stale in passes:
                store = stores[i]
                progress.set_postfix_str(Path(store.path).name)
                r, emb, tokens = compute_rewards(store, self.model_for(store), self.encoder,
                                                 batch_size, progress,
                                                 patches="patches" in self.caches)
                rewards[i] = rewards[i] if r is None else r
                values = {"embedding": emb.astype(FEATURE_DTYPES[self.dtypes["embedding"]]),
                          "patches": tokens}
                for kind in sorted(stale):
                    write_step_group(store.path, "features", self.caches[kind], values[kind],
                                     self.cache_attrs(kind, store))
        return rewards

    def write_label(self, store: TrajectoryStore, rewards: np.ndarray, name: str,
                    returns: ReturnSettings, normalization: tuple[float, float],
                    train: TrajectoryStore, force: bool) -> str:
        """``labels/<name>`` of ``store`` (rewards and returns-to-go), unless its fingerprint
        already matches; returns the fingerprint."""
        offset, scale = normalization
        attrs = {
            "reward_fingerprint": self.reward_fingerprint(store),
            "encoder": self.encoder_spec,
            "encoder_fingerprint": self.encoder.fingerprint,
            "reward": self.reward_spec,
            "instruction": self.target_of(store) or "goal: each episode's final frame",
            "gamma": returns.gamma,
            "subtract_min": returns.subtract_min,
            # only when set, so that the labels made before the option keep their fingerprints
            **({"subtract_max": True} if returns.subtract_max else {}),
            "reward_offset": offset,
            "return_scale": scale,
            "train_store": str(train.path),
        }
        if getattr(self.reward, "diagnostic", False):
            attrs["diagnostic"] = "the reward reads the env's privileged state"
        attrs["fingerprint"] = fingerprint([attrs])
        written = force or store.current_attrs("labels", name).get("fingerprint") != \
            attrs["fingerprint"]
        if written:
            return_to_go = normalized_returns(rewards, store.offsets, offset, scale, returns.gamma)
            write_step_group(store.path, "labels", name,
                             {"reward": rewards, "return": return_to_go}, attrs)
        print(f"arp label: {store.path}: labels/{name} "
              f"{'written' if written else 'up to date, skipped'}")
        return attrs["fingerprint"]


@stage("label")
def label(
    stores: list[str],
    name: str = "arp",
    encoder: dict[str, Any] | None = None,
    reward: dict[str, Any] | None = None,
    instruction: str | None = None,
    returns: ReturnSettings = ReturnSettings(),
    caches: Caches = NO_CACHES,
    batch_size: int = 256,
    force: bool = False,
    report_dir: str | None = None,
    plot_episodes: int = 3,
) -> Labelled:
    """Label stores with multimodal rewards and returns-to-go (first store: training split).

    Args:
        stores: store files; the first is the training split (its minimum reward and return
            scale apply to all).
        name: the label is written to ``labels/<name>``.
        encoder: encoder spec (default ``{name: mini_clip}``, the project-pretrained one).
        reward: reward spec (default ``{name: cosine, scale: 100}``).
        instruction: the text target; default the store's own instruction. A different text
            here is the paper's random-text ablation.
        returns: discount and normalization of the returns-to-go.
        caches: encoder outputs to cache beside the labels (embeddings, patch tokens and
            their augmented copies).
        batch_size: frames read from a store at a time, rounded down to a multiple of the
            encoder's own batch size (which alone decides the values).
        force: recompute even when the fingerprints match.
        report_dir: write reward-curve PNGs, TensorBoard figures and the reward-quality
            Spearman correlations (``reward_quality.json``, see
            :mod:`arp_lightning.reward_curves`) here.
        plot_episodes: episodes per store in the reward-curve figures.

    Returns:
        The label's fingerprints and the training store's instruction.
    """
    if not stores:
        raise ValueError("stores: give at least one store file (the first is the training split)")
    check_name("labels", name, "name")
    returns.check()
    augment = caches.augmentation()
    encoder_spec = dict(encoder or DEFAULT_ENCODER)
    check_checkpoint_field(encoder_spec, "encoder")
    with StoreLock(stores, exclusive=True):  # before any work: one line if in use
        opened = [TrajectoryStore(p) for p in stores]
        labeller = Labeller(encoder_spec, dict(reward or DEFAULT_REWARD), instruction, caches)
        rewards = labeller.rewards(opened, name, batch_size, force)
        train = opened[0]
        if augment is not None:
            write_augmented_patch_tokens(train, labeller.encoder, augment, caches.augment_copies,
                                         batch_size, force,
                                         augmented_features_name(caches.patch_tokens),
                                         labeller.cache_attrs("patches", train))
        normalization = returns.normalization(rewards[0], train.offsets)
        fingerprints = [labeller.write_label(store, r, name, returns, normalization, train, force)
                        for store, r in zip(opened, rewards, strict=True)]
        if report_dir is not None:
            from arp_lightning.reward_curves import write_reward_report

            write_reward_report([TrajectoryStore(p) for p in stores], name, report_dir,
                                plot_episodes)
    return Labelled(name, fingerprints, train.instruction)
