"""Experts (scripted policies that read the exact env state) and success-rate measurement.

The demonstrations of section 4 come from experts, and the expert's success rate is the
normalizer of the paper's expert-normalized score (agent success / expert success).

An env reports ``info["success"]`` on each step (the goal was reached) and
``info["level_seed"]`` on reset; that is all :func:`run_episode` and :func:`success_rate`
need, so they work for every game.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from arp_lightning.views import env_views, view_frames

ObservationPolicy = Callable[[Any], Any]


class Expert(ABC):
    """A policy that acts from the exact state of a single env, not from its pixels.

    ``reset(env)`` is called after each ``env.reset``; ``act(env)`` after it and after each
    ``env.step`` returns the next action. ``env.unwrapped`` gives the game's state, so an
    expert names the env classes whose state it reads in ``drives`` (empty: any env);
    :func:`check_drives` refuses another env in one line before anything is played.

    An expert that executes deliberate mistakes (noise injection, as in DART: Laskey et al.
    2017) says so in ``records_intended_actions`` and, after each ``act``, leaves in
    ``intended`` the action it meant where it executed another (None: it meant the one it
    returned). The executed action is what the env played and a world model learns from;
    the intended one is what a policy should imitate, so collection stores both.

    An expert that acts from what the agent sees (an RL agent's policy, as the paper's
    Procgen demonstrators are: section 4.1) reads it in ``observe``, which
    :func:`run_episode` calls with the observation ``reset`` or ``step`` returned, before
    the next ``act``: the observation as the env's wrappers give it, which ``env.unwrapped``
    does not hold.
    """

    drives: tuple[type, ...] = ()
    intended: Any = None

    @property
    def records_intended_actions(self) -> bool:
        """Whether ``act`` may execute a deliberate mistake (the default: never)."""
        return False

    def reset(self, env: gymnasium.Env) -> None:  # noqa: B027 (an optional hook)
        """Prepare for a new episode (the default keeps no state)."""

    def observe(self, observation: Any) -> None:  # noqa: B027 (an optional hook)
        """Read the observation the env just returned (the default ignores it)."""

    @abstractmethod
    def act(self, env: gymnasium.Env) -> Any:
        """The next action for the env's current state."""


def env_class(env_id: str, field: str = "env") -> type:
    """The class of ``env_id``'s unwrapped env, read from its registration (an env is made
    only where the entry point is not a class); an unknown id is one line naming ``field``."""
    from gymnasium.envs.registration import load_env_creator

    from arp_lightning.registry import ENVS

    if env_id not in ENVS:
        raise ValueError(f"{field}: unknown env '{env_id}'; registered envs: "
                         f"{', '.join(ENVS.names())}")
    creator = load_env_creator(gymnasium.spec(env_id).entry_point)
    if isinstance(creator, type):
        return creator
    env = gymnasium.make(env_id)
    game = type(env.unwrapped)
    env.close()
    return game


def check_drives(expert: Expert, env_id: str, field: str = "expert") -> None:
    """One line naming ``field`` unless ``expert`` can drive the env ``env_id``, with the
    registered experts that can."""
    from arp_lightning.registry import EXPERTS

    game = env_class(env_id)
    if not expert.drives or issubclass(game, expert.drives):
        return
    # experts made for this game; wrappers (their class drives any env) are not suggestions
    fits = [name for name in EXPERTS.names()
            if (drives := getattr(EXPERTS.get(name), "drives", ())) and issubclass(game, drives)]
    drives = " or ".join(cls.__name__ for cls in expert.drives)
    hint = f"; experts for it: {', '.join(fits)}" if fits else ""
    raise ValueError(f"{field}: {type(expert).__name__} drives {drives} envs, not {env_id} "
                     f"(a {game.__name__}){hint}")


@dataclass(frozen=True)
class Rollout:
    """One episode: T actions, and T + 1 frames when recorded, with as many of each extra
    view the env renders (``views``: name -> frames; :mod:`arp_lightning.views`);
    ``intended_actions``: the T actions the expert meant, where it records them (see
    :class:`Expert`), else None."""

    frames: np.ndarray | None
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool
    success: bool
    level_seed: int
    views: dict[str, np.ndarray] = field(default_factory=dict)
    intended_actions: np.ndarray | None = None


def run_episode(
    policy: Expert | ObservationPolicy,
    env: gymnasium.Env,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    record_frames: bool = True,
    max_steps: int | None = None,
) -> Rollout:
    """Play one episode with ``policy`` (an :class:`Expert`, or a callable ``obs -> action``);
    ``max_steps``: cut it there (``truncated``, not a success) unless it ended before."""
    obs, info = env.reset(seed=seed, options=options)
    expert = isinstance(policy, Expert)
    if expert:
        policy.reset(env)
    names = env_views(env) if record_frames else ()
    frames, actions, rewards = [obs] if record_frames else None, [], []
    views = {name: [frame] for name, frame in view_frames(info, names).items()}
    intended = [] if expert and policy.records_intended_actions else None
    terminated = truncated = success = False
    while not (terminated or truncated):
        if expert:
            policy.observe(obs)
        action = policy.act(env) if expert else policy(obs)
        if intended is not None:
            intended.append(action if policy.intended is None else policy.intended)
        obs, reward, terminated, truncated, step_info = env.step(action)
        actions.append(action)
        rewards.append(reward)
        success = bool(step_info.get("success", False))
        truncated = truncated or (not terminated and len(actions) == max_steps)
        if record_frames:
            frames.append(obs)
        for name, frame in view_frames(step_info, names).items():
            views[name].append(frame)
    return Rollout(
        frames=np.stack(frames) if record_frames else None,
        actions=np.asarray(actions),
        rewards=np.asarray(rewards, np.float32),
        terminated=bool(terminated),
        truncated=bool(truncated),
        success=success,
        level_seed=int(info.get("level_seed", -1)),
        views={name: np.stack(v) for name, v in views.items()},
        intended_actions=None if intended is None else np.asarray(intended),
    )


def success_rate(
    policy: Expert | ObservationPolicy, env: gymnasium.Env, num_episodes: int, seed: int = 0
) -> float:
    """Fraction of ``num_episodes`` episodes (levels drawn by the env from ``seed``) reached."""
    if num_episodes < 1:
        raise ValueError(f"num_episodes must be at least 1, got {num_episodes}")
    wins = 0
    for i in range(num_episodes):
        episode = run_episode(policy, env, seed=seed if i == 0 else None, record_frames=False)
        wins += episode.success
    return wins / num_episodes
