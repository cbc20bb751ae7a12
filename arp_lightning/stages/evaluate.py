"""``arp evaluate`` and ``arp cycle``: score a checkpoint on train/test envs, or measure the
cycle-consistency of its hidden states (paper, sections 4.1 and 4.5)."""

from __future__ import annotations

import importlib
import json
import math
import os
from pathlib import Path
from typing import Any

from arp_lightning.errors import read_checkpoint
from arp_lightning.evaluation.evaluate import Deployment, evaluate_policy, policy_cycle_consistency
from arp_lightning.registry import stage
from arp_lightning.stages.report import rate_text

MAZE_I_ENVS = {"train": "arp/MazeI-train-v0", "test": "arp/MazeI-test-v0"}


# The policies a checkpoint may hold; one without a class path (a fit outside ``arp fit``)
# holds the first.
POLICY_CLASSES = (
    "arp_lightning.models.arp_dt.ARPDecisionTransformer",
    "arp_lightning.models.arp_rssm.ARPRSSM",
)


def load_policy(ckpt: str, device: str = "cpu"):
    """The policy of a checkpoint and its DataModule settings (train store, label, ...)."""
    path = Path(ckpt)
    data = read_checkpoint(path, "ckpt")
    if "datamodule_hyper_parameters" not in data:
        raise ValueError(f"ckpt: {ckpt} holds no TrajectoryDataModule settings (train store)")
    class_path = data.get("hyper_parameters", {}).get("_class_path", POLICY_CLASSES[0])
    if class_path not in POLICY_CLASSES:
        raise ValueError(f"ckpt: {ckpt} holds a {class_path}, not a policy (one of "
                         f"{', '.join(POLICY_CLASSES)})")
    module, name = class_path.rsplit(".", 1)
    policy_class = getattr(importlib.import_module(module), name)
    policy = policy_class.load_from_checkpoint(path, map_location=device).eval()
    return policy, dict(data["datamodule_hyper_parameters"])


def write_json(path: Path, payload: dict[str, Any]) -> Path:
    """Write JSON atomically (temporary name, then rename); NaN becomes null."""
    path.parent.mkdir(parents=True, exist_ok=True)
    clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in payload.items()}
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(clean, indent=2, sort_keys=True) + "\n")
    os.replace(partial, path)
    return path


def _run_dir(ckpt: str) -> Path:
    """The run folder of a Lightning checkpoint (``<run>/checkpoints/x.ckpt``)."""
    parent = Path(ckpt).resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent


@stage("evaluate")
def evaluate(
    ckpt: str,
    envs: dict[str, str] | None = None,
    episodes: int = 100,
    quantile: float = 0.9,
    expert: str | dict[str, Any] = "maze_bfs",
    batch_size: int = 64,
    videos: int = 2,
    seed: int = 0,
    out: str | None = None,
    cache_dir: str | None = "runs/cache/expert",
    device: str = "cpu",
    env_kwargs: dict[str, Any] | None = None,
    env_instruction: bool = False,
    hparams: dict[str, Any] | None = None,
) -> None:
    """Roll out a checkpoint on train and test envs: success, expert-normalized score, length
    and goal-misgeneralization rate (NaN, null in the JSON, where the env declares none).

    Args:
        ckpt: a checkpoint written by ``arp fit`` (its DataModule names the train store and
            the return label, whose encoder, reward and normalization give the online rewards).
        envs: name -> Gymnasium id (default: Maze I train and test).
        episodes: levels per env (the paper: 100).
        quantile: target return = this quantile of the dataset's returns (paper: 0.9).
        expert: the expert whose success on the same levels normalizes the score.
        batch_size: envs stepped together (one policy and one reward call per step).
        videos: episodes per env logged as videos with their reward curves.
        seed: seeds the levels (reset(seed=seed + i)) and the sampled actions.
        out: results JSON (default: ``<run>/evaluation.json``); TensorBoard events and
            reward-curve PNGs go beside it.
        cache_dir: where the expert's results per level set are cached.
        device: torch device of the policy and the reward encoder.
        env_kwargs: keyword arguments of the envs (e.g. ``max_episode_steps`` for smoke runs),
            over those the training store was collected with (its ``provenance``), which
            apply otherwise.
        env_instruction: online rewards and text conditioning use each env's own
            instruction (a test env with a new one: CoinRun-bluegem, Maze III, section 4.3);
            false: the training label's.
        hparams: what identifies the run (method, task, seed, ...); written with the scores
            to TensorBoard's HParams tab (the checkpoint and seed by default).
    """
    policy, data = load_policy(ckpt, device)
    deployment = Deployment.from_store(policy, data["train"], data["label"], quantile)
    if played_with := deployment.env_kwargs_with(env_kwargs):
        print(f"arp evaluate: env_kwargs {json.dumps(played_with)}")
    metrics, played = evaluate_policy(
        policy, deployment, envs or MAZE_I_ENVS, episodes, expert, batch_size, videos, seed,
        cache_dir, env_kwargs=env_kwargs, use_env_instruction=env_instruction,
    )
    out_path = Path(out) if out else _run_dir(ckpt) / "evaluation.json"
    _log_evaluation(out_path.parent, played, metrics,
                    {"ckpt": str(ckpt), "seed": seed, **(hparams or {})})
    payload = {**metrics, "ckpt": str(ckpt), "episodes": episodes, "seed": seed,
               "quantile": quantile, "initial_return": deployment.initial_return}
    write_json(out_path, payload)
    for name in (envs or MAZE_I_ENVS):
        ended = ", ".join(f"{k.split('/outcome/')[1].replace('_', ' ')} {v:.3f}"
                          for k, v in metrics.items() if k.startswith(f"{name}/outcome/"))
        print(f"arp evaluate: {name}: success {metrics[f'{name}/success_rate']:.3f}, "
              f"expert-normalized {metrics[f'{name}/expert_normalized_score']:.3f}, "
              f"length {metrics[f'{name}/episode_length']:.1f}, goal misgeneralization "
              f"{rate_text(metrics[f'{name}/goal_misgeneralization'])}"
              + (f"; ended: {ended}" if ended else ""))
    print(f"arp evaluate: wrote {out_path}")


def _log_evaluation(folder: Path, played, metrics: dict[str, float],
                    hparams: dict[str, Any]) -> None:
    """Videos, reward curves, the scores as scalars, and ``hparams`` with the scores as the
    metrics of TensorBoard's HParams tab (one session per evaluation folder)."""
    from torch.utils.tensorboard import SummaryWriter

    from arp_lightning.evaluation.scores import log_hparams, log_rollouts, reward_curves_figure

    folder.mkdir(parents=True, exist_ok=True)
    with SummaryWriter(str(folder / "evaluation")) as writer:
        log_hparams(writer, hparams, {f"eval/{k}": v for k, v in metrics.items()})
        for name, records in played.items():
            log_rollouts(writer, name, records, 0)
            recorded = [r for r in records if r.frames]
            if recorded:
                reward_curves_figure(recorded, name).savefig(folder / f"reward_curves_{name}.png")


def _log_scalars(folder: Path, scalars: dict[str, float]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    from arp_lightning.evaluation.scores import log_scalars

    with SummaryWriter(str(folder)) as writer:
        log_scalars(writer, scalars)


@stage("cycle")
def cycle(
    ckpt: str,
    env: str = "arp/MazeI-test-v0",
    levels: int = 10,
    attempts: int = 8,
    last_steps: int = 10,
    quantile: float = 0.9,
    expert: str | dict[str, Any] = "maze_bfs",
    batch_size: int = 64,
    seed: int = 0,
    out: str | None = None,
    cache_dir: str | None = "runs/cache/expert",
    device: str = "cpu",
    env_kwargs: dict[str, Any] | None = None,
    env_instruction: bool = False,
) -> None:
    """Cycle-consistency of a checkpoint's hidden states on test levels (paper, Table 5).

    Args:
        ckpt: a checkpoint written by ``arp fit``.
        env: the Gymnasium id to play (the paper: the test env).
        levels: how many levels (the paper: 10).
        attempts: sampled rollouts per level, to find a success and a failure on each.
        last_steps: steps at the end of each trajectory that are compared (the paper: 10).
        quantile: target return quantile, as in ``arp evaluate``.
        expert: gives the goal frames of goal-conditioned policies.
        batch_size: envs stepped together.
        seed: seeds the levels and the sampled actions.
        out: results JSON (default: ``<run>/cycle_consistency.json``).
        cache_dir: where the expert's results are cached.
        device: torch device.
        env_kwargs: keyword arguments of the envs, over the training store's (as in
            ``arp evaluate``).
        env_instruction: the env's own instruction for the online reward and text
            conditioning (as in ``arp evaluate``).
    """
    policy, data = load_policy(ckpt, device)
    deployment = Deployment.from_store(policy, data["train"], data["label"], quantile)
    table = policy_cycle_consistency(policy, deployment, env, levels, attempts, last_steps,
                                     expert, batch_size, seed, cache_dir, env_kwargs,
                                     env_instruction)
    out_path = Path(out) if out else _run_dir(ckpt) / "cycle_consistency.json"
    write_json(out_path, {**table, "ckpt": str(ckpt), "env": env, "seed": seed})
    _log_scalars(out_path.parent / "evaluation", {f"cycle/{k}": v for k, v in table.items()})
    for key, value in table.items():
        print(f"arp cycle: {key}: {value:.1f}")
    print(f"arp cycle: wrote {out_path}")
