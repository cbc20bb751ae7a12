"""Training PPO with stable-baselines3 for ``arp train-expert``: the env, the checkpoints and
the resumed model (Schulman et al. 2017). The stage (:mod:`arp_lightning.stages.train_expert`)
holds the settings and imports this module only when it runs, so no other ``arp`` command
loads stable-baselines3.

A checkpoint is written whole under a temporary name and renamed
(:mod:`arp_lightning.atomic`), so a kill at any moment leaves the previous one usable.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from arp_lightning.atomic import atomic_path, copy_atomic, write_json_atomic

TENSORBOARD_RUN = "ppo"
SUCCESS_WINDOW = 100  # episodes behind progress.json's success rate (SB3's own window)
# the Nature CNN's three convolutions (8 / 4, 4 / 2, 3 / 1) need this many pixels a side
NATURE_CNN_MIN_FRAME = 36


def training_env(env_id: str, env_kwargs: dict[str, Any], n_envs: int, seed: int) -> VecEnv:
    """``n_envs`` copies of the env in SB3's ``DummyVecEnv``, each in a ``Monitor`` that keeps
    every finished episode's ``success`` (read for :func:`success_rate`)."""
    venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs,
                        monitor_kwargs={"info_keywords": ("success",)})
    side = min(venv.observation_space.shape[:2])
    if side < NATURE_CNN_MIN_FRAME:
        venv.close()
        raise ValueError(f"env_kwargs: PPO's CnnPolicy needs frames of at least "
                         f"{NATURE_CNN_MIN_FRAME} pixels a side, {env_id} gives {side}")
    return venv


def success_rate(model: PPO) -> tuple[float | None, int]:
    """The fraction of the last (up to :data:`SUCCESS_WINDOW`) finished episodes that
    succeeded, None before any, and how many episodes that is."""
    episodes = list(model.ep_info_buffer or ())
    if not episodes:
        return None, 0
    return sum(bool(e["success"]) for e in episodes) / len(episodes), len(episodes)


def save_model_atomic(model: PPO, path: Path) -> None:
    """``model.save`` to ``path``, whole or not at all."""
    with atomic_path(path) as partial, open(partial, "wb") as out:
        model.save(out)


class Checkpoints(BaseCallback):
    """Saves a checkpoint and the ``last`` one every ``every`` timesteps and at the end, each
    with the ``progress`` record; logs the success rate to TensorBoard after each rollout."""

    def __init__(self, out: Path, every: int, settings: dict[str, Any],
                 total_timesteps: int, earlier_seconds: float, last: str,
                 progress: str) -> None:
        super().__init__()
        self.out, self.every, self.settings = out, every, settings
        self.last, self.progress = last, progress
        self.total_timesteps = total_timesteps
        self.earlier_seconds = earlier_seconds
        self.start = time.monotonic()
        self.start_timesteps = 0
        self.next_checkpoint = 0

    def _on_training_start(self) -> None:
        self.start_timesteps = self.num_timesteps
        self.next_checkpoint = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_checkpoint:
            checkpoint = self.out / f"ppo_{self.num_timesteps}_steps.zip"
            save_model_atomic(self.model, checkpoint)
            copy_atomic(checkpoint, self.out / self.last)
            self.write_progress()
            self.next_checkpoint = (self.num_timesteps // self.every + 1) * self.every
        return True

    def _on_rollout_end(self) -> None:
        rate, _ = success_rate(self.model)
        if rate is not None:
            self.logger.record("rollout/success_rate", rate)

    def _on_training_end(self) -> None:
        save_model_atomic(self.model, self.out / self.last)
        self.write_progress()

    def write_progress(self) -> None:
        """Write the ``progress`` record of the model as it is now, print it in one line."""
        seconds = time.monotonic() - self.start
        rate, episodes = success_rate(self.model)
        record = {
            "timesteps": self.num_timesteps, "total_timesteps": self.total_timesteps,
            "wall_seconds": round(self.earlier_seconds + seconds, 1),
            "steps_per_second": round((self.num_timesteps - self.start_timesteps)
                                      / max(seconds, 1e-9), 1),
            "success_rate": rate, "episodes": episodes, "checkpoint": self.last,
            "settings": self.settings,
        }
        write_json_atomic(self.out / self.progress, record)
        shown = "n/a" if rate is None else f"{rate:.2f}"
        print(f"train-expert: {self.num_timesteps}/{self.total_timesteps} timesteps, "
              f"success {shown} over {episodes} episodes, "
              f"{record['steps_per_second']:.0f} steps/s")


def ppo_model(out: Path, last: Path, venv: VecEnv, algorithm: dict[str, Any], seed: int,
              device: str) -> PPO:
    """The run's model: resumed from ``last`` if there is one, else a new one with the
    ``algorithm``'s keyword arguments (TensorBoard logs in ``out/tensorboard``)."""
    tensorboard = str(out / "tensorboard")
    if not last.is_file():
        return PPO("CnnPolicy", venv, seed=seed, device=device, tensorboard_log=tensorboard,
                   stats_window_size=SUCCESS_WINDOW, verbose=0, **algorithm)
    model = PPO.load(last, env=venv, device=device, tensorboard_log=tensorboard)
    # a resumed session draws other levels and noise than the first one did
    model.set_random_seed(seed + model.num_timesteps)
    return model
