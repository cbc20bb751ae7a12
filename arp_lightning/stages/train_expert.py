"""``arp train-expert``: an RL expert, a PPO agent (stable-baselines3) trained on an env.

The paper's Procgen demonstrations are sampled rollouts of RL agents trained for 200M steps
(section 4.1), not a planner's: a sampled policy's action is not a function of the frame,
so a return-to-go carries something the frame does not. This stage trains such an agent,
PPO (Schulman et al. 2017) with stable-baselines3's ``CnnPolicy`` (the Nature CNN over
images scaled to [0, 1]), and the ``ppo`` expert (``plugins/experts/ppo.py``) samples its
actions into demonstrations through ``arp collect``.

It writes into ``out_dir``: ``ppo_<timesteps>_steps.zip`` every ``checkpoint_every``
timesteps and ``last.zip`` (the newest of them, and the final model), each written whole
under a temporary name and renamed (:mod:`arp_lightning.atomic`), so a kill at any moment
leaves the previous checkpoint usable; ``progress.json`` (timesteps, wall seconds over all
sessions, the success rate of the last episodes, the run's settings); TensorBoard logs in
``tensorboard/``. Rerunning the same command resumes from ``last.zip`` and trains on to
``total_timesteps``; a larger ``total_timesteps`` extends a finished run.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch

from arp_lightning.expert import env_class
from arp_lightning.fingerprint import canonical_json
from arp_lightning.registry import stage

LAST_CHECKPOINT = "last.zip"
PROGRESS_FILE = "progress.json"


@dataclass(frozen=True)
class PPOSettings:
    """PPO's hyperparameters (Schulman et al. 2017). The defaults are Procgen's PPO (Cobbe
    et al. 2020: 256 steps x 64 envs, 8 minibatches, 3 epochs, lr 5e-4, gamma 0.999,
    lambda 0.95, clip 0.2, entropy 0.01) with 16 envs, sized for a 2-core machine.

    Args:
        n_envs: envs stepped side by side (Procgen PPO: 64).
        n_steps: steps each env plays per rollout; a rollout is n_envs x n_steps samples.
        batch_size: samples per minibatch; it must divide the rollout (Procgen PPO: 8
            minibatches, here 16 x 256 / 8).
        n_epochs: passes over each rollout.
        learning_rate: Adam's step size, constant.
        gamma: discount of the returns PPO maximizes.
        gae_lambda: lambda of the generalized advantage estimate (Schulman et al. 2016).
        clip_range: epsilon of PPO's clipped probability ratio.
        ent_coef: weight of the entropy bonus.
    """

    n_envs: int = 16
    n_steps: int = 256
    batch_size: int = 512
    n_epochs: int = 3
    learning_rate: float = 5e-4
    gamma: float = 0.999
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01

    def check(self) -> None:
        """One line naming ``ppo.<field>`` for a setting PPO cannot train with."""
        for name in ("n_envs", "n_steps", "n_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"ppo.{name}: expected at least 1, got {getattr(self, name)}")
        rollout = self.n_envs * self.n_steps
        if not 1 < self.batch_size <= rollout or rollout % self.batch_size:
            raise ValueError(f"ppo.batch_size: expected a divisor > 1 of the rollout's n_envs x "
                             f"n_steps = {rollout} samples, got {self.batch_size}")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"ppo.{name}: expected a value in (0, 1], got "
                                 f"{getattr(self, name)}")
        if self.learning_rate <= 0 or self.clip_range <= 0 or self.ent_coef < 0:
            raise ValueError("ppo: expected learning_rate > 0, clip_range > 0, ent_coef >= 0, "
                             f"got {self.learning_rate}, {self.clip_range}, {self.ent_coef}")

    def algorithm_kwargs(self) -> dict[str, Any]:
        """The settings as ``PPO``'s keyword arguments (n_envs is the env's)."""
        return {k: v for k, v in asdict(self).items() if k != "n_envs"}


def read_progress(out: Path) -> dict[str, Any]:
    """``out_dir``'s ``progress.json`` ({} before the first checkpoint)."""
    path = out / PROGRESS_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


def run_settings(env: str, env_kwargs: dict[str, Any], ppo: PPOSettings) -> dict[str, Any]:
    """What a run must keep across sessions, as ``progress.json`` holds it (JSON values)."""
    return json.loads(canonical_json({"env": env, "env_kwargs": env_kwargs, "ppo": asdict(ppo)}))


def flat_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with the PPO group's fields as ``ppo.<field>`` (the names the CLI reads)."""
    top = {k: v for k, v in settings.items() if k != "ppo"}
    return {**top, **{f"ppo.{k}": v for k, v in settings.get("ppo", {}).items()}}


def check_same_run(out: Path, before: dict[str, Any] | None, settings: dict[str, Any]) -> None:
    """One line unless the run in ``out`` (if any; ``before``: its settings) was trained with
    ``settings``: resuming with other ones would mix two runs in one checkpoint."""
    if before is None or before == settings:
        return
    then, now = flat_settings(before), flat_settings(settings)
    key = next(k for k in sorted({*then, *now}) if then.get(k) != now.get(k))
    raise ValueError(f"train-expert: {out} holds a run with {key}: {then.get(key)!r}, not "
                     f"{now.get(key)!r}; give another out_dir or the run's settings")


def check_device(device: str) -> None:
    """One line naming ``device`` unless torch knows it (or it is ``auto``)."""
    if device == "auto":
        return
    try:
        torch.device(device)
    except RuntimeError as exc:
        raise ValueError(f"device: expected auto, cpu, cuda or cuda:<n>, got {device!r}") from exc


@stage("train-expert")
def train_expert(
    env: str,
    out_dir: str,
    total_timesteps: int,
    ppo: PPOSettings = PPOSettings(),
    env_kwargs: dict[str, Any] | None = None,
    checkpoint_every: int = 1_000_000,
    seed: int = 0,
    device: str = "auto",
) -> dict[str, Any]:
    """Train a PPO agent (stable-baselines3) on an env: an RL expert for ``arp collect``.

    Args:
        env: Gymnasium id of the training env (``arp plugins`` lists them), e.g.
            ``arp/MazeI-train-v0`` (Maze I's 500 training levels).
        out_dir: folder of the checkpoints, ``last.zip``, ``progress.json`` and
            ``tensorboard/``; a rerun with the same out_dir resumes there.
        total_timesteps: env steps to train for in all (over every session), rounded up
            to whole rollouts.
        ppo: PPO's hyperparameters (defaults after Procgen's PPO).
        env_kwargs: extra keyword arguments of ``gymnasium.make`` (e.g. ``frame_size``).
        checkpoint_every: timesteps between checkpoints.
        seed: seeds the policy's initialization, the envs' levels and PPO's sampling.
        device: torch device of the policy (``auto``: a GPU where there is one).

    Returns:
        The ``progress.json`` record of ``last.zip``.
    """
    from arp_lightning.ppo_training import TENSORBOARD_RUN, Checkpoints, ppo_model, training_env

    env_class(env)
    ppo.check()
    check_device(device)
    if total_timesteps < 1 or checkpoint_every < 1:
        raise ValueError("train-expert: total_timesteps and checkpoint_every must be at least "
                         f"1, got {total_timesteps} and {checkpoint_every}")
    out = Path(out_dir)
    kwargs = dict(env_kwargs or {})
    settings = run_settings(env, kwargs, ppo)
    progress = read_progress(out)
    check_same_run(out, progress.get("settings"), settings)
    if progress.get("timesteps", 0) >= total_timesteps:
        print(f"train-expert: {out / LAST_CHECKPOINT} has {progress['timesteps']} timesteps, "
              f"up to date")
        return progress
    venv = training_env(env, kwargs, ppo.n_envs, seed + progress.get("timesteps", 0))
    model = ppo_model(out, out / LAST_CHECKPOINT, venv, ppo.algorithm_kwargs(), seed, device)
    callback = Checkpoints(out, checkpoint_every, settings, total_timesteps,
                           progress.get("wall_seconds", 0.0), LAST_CHECKPOINT, PROGRESS_FILE)
    model.learn(total_timesteps - model.num_timesteps, callback=callback,
                tb_log_name=TENSORBOARD_RUN, reset_num_timesteps=model.num_timesteps == 0)
    venv.close()
    return read_progress(out)
