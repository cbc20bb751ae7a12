"""``arp collect``: expert demonstrations into one trajectory store per split.

Any registered env id and expert name work together. Each split plays its own episodes
from its own seed, optionally on another env (the test env's store holds goal images for
the goal-conditioned baselines) or on another level range (validation from held-out levels
of the training distribution). Stores are written under ``out_dir`` as ``<split>.h5``,
each appearing only once complete (:class:`~arp_lightning.store.StoreWriter`), and
record their settings (``provenance``: env, ``env_kwargs``, expert, split, fingerprint).
A rerun with the same settings keeps the stores already finished and collects the rest,
so an interrupted collection resumes; the stores are locked while they are written.

Episodes the expert fails are drawn again (up to three attempts per episode asked) unless
``keep_failures``; with ``max_length`` an episode is cut after that many steps and counts
as a failure, so a stochastic expert's demonstrations are its rollouts that succeed within
a length cap, as the paper's Procgen demonstrations are (section 4.1).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium
from tqdm import tqdm

from arp_lightning.expert import Expert, check_drives, env_class, run_episode
from arp_lightning.fingerprint import fingerprint
from arp_lightning.registry import EXPERTS, stage
from arp_lightning.store import StoreError, StoreLock, StoreWriter, TrajectoryStore
from arp_lightning.views import env_views

STORE_SUFFIX = ".h5"
MAX_ATTEMPTS_PER_EPISODE = 3


@dataclass
class Split:
    """One store: how many episodes, from which seed, env and levels.

    ``env`` defaults to the stage's ``env``; ``start_level`` / ``num_levels`` (Procgen's
    level range) default to the env's own.
    """

    episodes: int
    seed: int = 0
    env: str | None = None
    start_level: int | None = None
    num_levels: int | None = None


def make_env(env_id: str, env_kwargs: dict[str, Any], split: Split) -> gymnasium.Env:
    levels = {k: v for k, v in (("start_level", split.start_level),
                                ("num_levels", split.num_levels)) if v is not None}
    return gymnasium.make(env_id, **{**env_kwargs, **levels})


def expert_record(expert: Expert) -> dict[str, Any]:
    """What an expert adds to the settings of the stores it fills: whether it records the
    actions it intended beside those it executed (the recovery demonstrations' labels)."""
    return {"intended_actions": expert.records_intended_actions}


def provenance(env_id: str, env_kwargs: dict[str, Any], expert: str | dict[str, Any],
               split: Split, instruction: str | None, keep_failures: bool,
               demonstrator: Expert, max_length: int | None = None) -> dict[str, Any]:
    """What determines a split's store, with its ``fingerprint`` (a digest of the rest);
    ``max_length`` is recorded only where given, so stores collected before it existed
    keep their fingerprints."""
    cap = {} if max_length is None else {"max_length": max_length}
    record = {"stage": "collect", "env": env_id, "env_kwargs": env_kwargs, "expert": expert,
              "split": {**asdict(split), "env": env_id}, "instruction": instruction,
              "keep_failures": keep_failures, **cap, **expert_record(demonstrator)}
    return {**record, "fingerprint": fingerprint(record)}


@dataclass(frozen=True)
class CollectedStore:
    """A split's finished store: its file, its instruction and the fingerprint of the
    settings it was collected with (its ``provenance``)."""

    path: Path
    instruction: str
    fingerprint: str


def finished_store(path: Path, settings: str) -> CollectedStore | None:
    """The store at ``path`` where it is finished and was collected with the settings of
    fingerprint ``settings``; None otherwise."""
    try:
        store = TrajectoryStore(path)
    except StoreError:
        return None
    same = store.provenance.get("fingerprint") == settings
    instruction = store.instruction
    store.close()
    return CollectedStore(path, instruction, settings) if same else None


def collect_split(
    path: Path, env: gymnasium.Env, expert: Expert, split: Split, instruction: str,
    keep_failures: bool, name: str, record: dict[str, Any], max_length: int | None = None,
) -> Path:
    """Play ``split.episodes`` expert episodes into the store at ``path``, with the extra
    camera views the env renders (:mod:`arp_lightning.views`) beside the frames, and the
    actions the expert meant beside those it executed where it makes deliberate mistakes;
    an episode is cut after ``max_length`` steps (a failure) where given."""
    frame_shape = env.observation_space.shape
    with StoreWriter(path, env_id=env.spec.id, instruction=instruction,
                     action_space=env.action_space, frame_shape=frame_shape,
                     provenance=record, views=env_views(env),
                     intended_actions=expert.records_intended_actions) as writer:
        seed: int | None = split.seed
        attempts = 0
        with tqdm(total=split.episodes, desc=f"collect {name}", unit="ep") as progress:
            while writer.num_episodes < split.episodes:
                attempts += 1
                if attempts > MAX_ATTEMPTS_PER_EPISODE * split.episodes:
                    within = "" if max_length is None else f" within {max_length} steps"
                    raise ValueError(
                        f"collect {name}: the expert succeeded{within} on only "
                        f"{writer.num_episodes} of {attempts - 1} episodes; set "
                        "keep_failures: true to store failures"
                    )
                episode = run_episode(expert, env, seed=seed, max_steps=max_length)
                seed = None
                if not (episode.success or keep_failures):
                    continue
                writer.add_episode(
                    episode.frames, episode.actions, episode.rewards, episode.terminated,
                    episode.truncated, episode.success, episode.level_seed, episode.views,
                    episode.intended_actions,
                )
                progress.update()
    return path


@stage("collect")
def collect(
    env: str,
    expert: str | dict[str, Any],
    out_dir: str,
    splits: dict[str, Split],
    env_kwargs: dict[str, Any] | None = None,
    instruction: str | None = None,
    keep_failures: bool = False,
    max_length: int | None = None,
    overwrite: bool = False,
) -> dict[str, CollectedStore]:
    """Collect expert demonstrations into one trajectory store per split.

    Args:
        env: Gymnasium id of the training env (``arp plugins`` lists them).
        expert: a registered expert name, or ``{name: ..., <kwargs>}``.
        out_dir: folder of the stores, ``<out_dir>/<split>.h5``.
        splits: split name -> :class:`Split` (episodes, seed, env, start_level, num_levels).
        env_kwargs: extra keyword arguments of ``gymnasium.make`` (e.g. ``frame_size``;
            Pick Up Cup's ``wrist_camera: true`` records its wrist view too).
        instruction: the task's text; default: the env's own ``instruction``.
        keep_failures: store episodes the expert failed too (default: draw another).
        max_length: the length cap: an episode still running after this many steps is cut
            there and counts as a failure (kept only with ``keep_failures``, as truncated);
            default: the env's own step limit alone.
        overwrite: replace existing stores instead of stopping (stores collected with the
            same settings are kept without it).

    Returns:
        Split name -> its store, with its instruction and settings' fingerprint.
    """
    if not splits:
        raise ValueError("collect: splits is empty; give at least one, e.g. train: {episodes: 10}")
    if max_length is not None and max_length < 1:
        raise ValueError(f"collect: max_length must be at least 1 (or null), got {max_length}")
    demonstrator = EXPERTS.build(expert)
    for name, split in splits.items():
        if split.episodes < 1:
            raise ValueError(f"collect: splits.{name}.episodes must be at least 1")
        field = f"splits.{name}.env" if split.env else "env"
        env_class(split.env or env, field)
        check_drives(demonstrator, split.env or env)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    targets = {name: out / f"{name}{STORE_SUFFIX}" for name in splits}
    kwargs = dict(env_kwargs or {})
    records = {name: provenance(split.env or env, kwargs, expert, split, instruction,
                                keep_failures, demonstrator, max_length)
               for name, split in splits.items()}
    with StoreLock(targets.values(), exclusive=True):
        done = {} if overwrite else {
            name: finished_store(targets[name], records[name]["fingerprint"]) for name in splits}
        todo = [name for name in splits if done.get(name) is None]
        stale = [str(targets[name]) for name in todo if targets[name].exists()]
        if stale and not overwrite:
            raise ValueError(f"collect: {stale[0]} exists; set overwrite: true to replace it "
                             "(it was collected with other settings)")
        for name in splits:
            if name not in todo:
                print(f"collect: {targets[name]} up to date, skipped")
        for name in todo:
            done[name] = _collect_one(targets[name], splits[name], env, kwargs, demonstrator,
                                      instruction, keep_failures, name, records[name],
                                      max_length)
    return {name: done[name] for name in splits}


def _collect_one(path: Path, split: Split, env: str, env_kwargs: dict[str, Any],
                 demonstrator: Expert, instruction: str | None, keep_failures: bool, name: str,
                 record: dict[str, Any], max_length: int | None) -> CollectedStore:
    """Make the split's env, check it has an instruction, and play its store."""
    split_env = make_env(split.env or env, env_kwargs, split)
    text = instruction or getattr(split_env.unwrapped, "instruction", None)
    if not text:
        raise ValueError(f"collect: env '{split_env.spec.id}' has no instruction; "
                         "set the instruction field")
    collect_split(path, split_env, demonstrator, split, text, keep_failures, name, record,
                  max_length)
    split_env.close()
    print(f"collect: wrote {path}")
    return CollectedStore(path, text, record["fingerprint"])
