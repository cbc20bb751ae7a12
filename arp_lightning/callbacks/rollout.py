"""Rollout evaluation and cycle-consistency during training, logged to the trainer's logger."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import lightning.pytorch as pl

from arp_lightning.evaluation.evaluate import (
    Deployment,
    RolloutSettings,
    evaluate_policy,
    policy_cycle_consistency,
)
from arp_lightning.evaluation.scores import log_rollouts


def _deployment(trainer: pl.Trainer, policy: pl.LightningModule, quantile: float) -> Deployment:
    dm = trainer.datamodule
    if dm is None:
        raise ValueError("rollout evaluation needs the TrajectoryDataModule (its train store)")
    return Deployment.from_store(policy, dm.hparams.train, dm.hparams.label, quantile)


def _due(trainer: pl.Trainer, every_n_epochs: int) -> bool:
    last = trainer.current_epoch + 1 >= (trainer.max_epochs or 0)
    return last or (every_n_epochs > 0 and (trainer.current_epoch + 1) % every_n_epochs == 0)


class RolloutEvaluation(pl.Callback):
    """Every ``every_n_epochs`` epochs and after the last one: ``episodes`` rollouts per env.

    ``envs`` maps a name (``train``, ``test``) to a Gymnasium id. Logs
    ``eval/<name>/{success_rate, expert_normalized_score, episode_length,
    goal_misgeneralization}`` (reduced across ranks; each rank plays its share of the
    levels; the goal-misgeneralization rate is NaN for an env whose variant declares no
    ``misgeneralization``), and on rank 0 ``videos`` rollout videos per env with their
    reward curves. The envs get the training store's collection ``env_kwargs``, updated
    with ``env_kwargs``.
    """

    def __init__(
        self,
        envs: Mapping[str, str],
        episodes: int = 100,
        every_n_epochs: int = 10,
        quantile: float = 0.9,
        expert: str | dict[str, Any] = "maze_bfs",
        batch_size: int = 64,
        videos: int = 2,
        seed: int = 0,
        cache_dir: str | None = "runs/cache/expert",
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self.envs, self.episodes, self.every_n_epochs = dict(envs), episodes, every_n_epochs
        self.quantile, self.videos = quantile, videos
        self.settings = RolloutSettings(expert, batch_size, seed, cache_dir, env_kwargs)
        self.last_metrics: dict[str, float] = {}

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not _due(trainer, self.every_n_epochs) or trainer.sanity_checking:
            return
        was_training = pl_module.training
        pl_module.eval()
        metrics, played = evaluate_policy(
            pl_module, _deployment(trainer, pl_module, self.quantile), self.envs, self.episodes,
            self.settings, self.videos, trainer.global_rank, trainer.world_size,
        )
        pl_module.train(was_training)
        self.last_metrics = metrics
        pl_module.log_dict({f"eval/{k}": v for k, v in metrics.items()}, rank_zero_only=True)
        writer = getattr(trainer.logger, "experiment", None)
        if trainer.is_global_zero and hasattr(writer, "add_figure"):
            for name, records in played.items():
                log_rollouts(writer, name, records, trainer.global_step)


class CycleConsistencyEvaluation(pl.Callback):
    """After training (and every ``every_n_epochs``): cycle-consistency on test levels."""

    def __init__(
        self,
        env: str,
        levels: int = 10,
        attempts: int = 8,
        last_steps: int = 10,
        every_n_epochs: int = 0,
        quantile: float = 0.9,
        expert: str | dict[str, Any] = "maze_bfs",
        batch_size: int = 64,
        seed: int = 0,
        cache_dir: str | None = "runs/cache/expert",
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self.env, self.levels, self.attempts, self.last_steps = env, levels, attempts, last_steps
        self.every_n_epochs, self.quantile = every_n_epochs, quantile
        self.settings = RolloutSettings(expert, batch_size, seed, cache_dir, env_kwargs)
        self.last_table: dict[str, float] = {}

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not _due(trainer, self.every_n_epochs) or not trainer.is_global_zero:
            return
        was_training = pl_module.training
        pl_module.eval()
        self.last_table, _ = policy_cycle_consistency(
            pl_module, _deployment(trainer, pl_module, self.quantile), self.env, self.levels,
            self.attempts, self.last_steps, self.settings,
        )
        pl_module.train(was_training)
        pl_module.log_dict({f"cycle/{k}": v for k, v in self.last_table.items()},
                           rank_zero_only=True)
