"""``arp evaluate``, ``arp cycle`` and ``arp return-sensitivity``: score a checkpoint on
train/test envs, measure the cycle-consistency of its hidden states (paper, sections 4.1 and
4.5), or how far its action moves with its return-to-go (section 3.2)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from arp_lightning.atomic import save_figure_atomic, write_json_atomic
from arp_lightning.errors import read_checkpoint
from arp_lightning.evaluation.cycle_consistency import hidden_state_projection
from arp_lightning.evaluation.evaluate import (
    DEFAULT_ROLLOUT,
    Deployment,
    OnlineRewards,
    RolloutSettings,
    evaluate_policy,
    policy_cycle_consistency,
)
from arp_lightning.evaluation.return_sensitivity import check_reads_return
from arp_lightning.evaluation.return_sensitivity import return_sensitivity as sensitivity
from arp_lightning.evaluation.return_sweep import (
    SweepPoint,
    initial_returns,
    return_sweep,
    span_text,
    success_span,
    sweep_figure,
    sweep_quantiles,
    sweep_record,
)
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.registry import stage
from arp_lightning.stages.report import json_ready, rate_text

MAZE_I_ENVS = {"train": "arp/MazeI-train-v0", "test": "arp/MazeI-test-v0"}

# The policies a checkpoint may hold; one without a class path (a fit outside ``arp fit``)
# holds the first.
POLICY_CLASSES = (ARPDecisionTransformer, ARPRSSM)


def policy_class(hyper_parameters: Mapping[str, Any], ckpt: str) -> type:
    """The policy class a checkpoint's hyperparameters name (``_class_path``, which
    ``arp fit`` records), matched by class name so that a class that moved between modules
    still loads; one of :data:`POLICY_CLASSES`."""
    class_path = hyper_parameters.get("_class_path")
    if class_path is None:
        return POLICY_CLASSES[0]
    known = {cls.__name__: cls for cls in POLICY_CLASSES}
    name = class_path.rsplit(".", 1)[-1]
    if name not in known:
        raise ValueError(f"ckpt: {ckpt} holds a {class_path}, not a policy (one of "
                         f"{', '.join(known)})")
    return known[name]


def load_policy(ckpt: str, device: str = "cpu"):
    """The policy of a checkpoint and its DataModule settings (train store, label, ...)."""
    path = Path(ckpt)
    data = read_checkpoint(path, "ckpt")
    if "datamodule_hyper_parameters" not in data:
        raise ValueError(f"ckpt: {ckpt} holds no TrajectoryDataModule settings (train store)")
    policy_cls = policy_class(data.get("hyper_parameters", {}), ckpt)
    policy = policy_cls.load_from_checkpoint(path, map_location=device).eval()
    return policy, dict(data["datamodule_hyper_parameters"])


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
    videos: int = 2,
    out: str | None = None,
    device: str = "cpu",
    hparams: dict[str, Any] | None = None,
    rollout: RolloutSettings = DEFAULT_ROLLOUT,
    return_quantiles: list[float] | None = None,
    online_rewards: OnlineRewards = "measured",
) -> dict[str, Any]:
    """Roll out a checkpoint on train and test envs: success, expert-normalized score, length
    and goal-misgeneralization rate (NaN, null in the JSON, where the env declares none);
    with ``return_quantiles``, the target-return sweep too.

    Args:
        ckpt: a checkpoint written by ``arp fit`` (its DataModule names the train store and
            the return label, whose encoder, reward and normalization give the online rewards).
        envs: name -> Gymnasium id (default: Maze I train and test).
        episodes: levels per env (the paper: 100).
        quantile: target return = this quantile of the dataset's returns (paper: 0.9).
        videos: episodes per env logged as videos with their reward curves.
        out: results JSON (default: ``<run>/evaluation.json``); TensorBoard events and
            reward-curve PNGs go beside it.
        device: torch device of the policy and the reward encoder.
        hparams: what identifies the run (method, task, seed, ...); written with the scores
            to TensorBoard's HParams tab (the checkpoint and seed by default).
        rollout: how the policy is played (expert, batch size, seed, env kwargs, ...).
        return_quantiles: after the evaluation, play the same levels once per quantile with
            R_0 = that quantile of the label's returns (the Decision Transformer's
            target-return plot, section 3.2): ``return_sweep`` in the JSON (per env its
            ``success_span`` and points), ``return_sweep.png`` beside it; null: no sweep. A
            policy not conditioned on a return (InstructRL, BC) is refused in one line.
        online_rewards: "measured": R_t falls by the reward measured on each frame (ARP,
            section 3.2); "mean": by the label's mean reward at every step, the diagnostic
            control in which R_t only counts steps (written to the JSON as
            ``online_rewards``).

    Returns:
        The scores, as written to ``out``.
    """
    policy, data = load_policy(ckpt, device)
    if return_quantiles is not None:
        check_reads_return(policy, ckpt, "return_quantiles", "a return sweep")
        return_quantiles = sweep_quantiles(return_quantiles)
    deployment = Deployment.from_store(policy, data["train"], data["label"], quantile,
                                       online_rewards)
    if played_with := deployment.env_kwargs_with(rollout.env_kwargs):
        print(f"arp evaluate: env_kwargs {json.dumps(played_with)}")
    envs = envs or MAZE_I_ENVS
    metrics, played = evaluate_policy(policy, deployment, envs, episodes, rollout, videos)
    out_path = Path(out) if out else _run_dir(ckpt) / "evaluation.json"
    _log_evaluation(out_path.parent, played, metrics,
                    {"ckpt": str(ckpt), "seed": rollout.seed, **(hparams or {})})
    scores = json_ready({**metrics, "ckpt": str(ckpt), "episodes": episodes,
                         "seed": rollout.seed, "quantile": quantile,
                         "initial_return": deployment.initial_return,
                         **({"online_rewards": online_rewards}
                            if online_rewards != "measured" else {})})
    for name in envs:
        _print_scores(name, metrics)
    if return_quantiles is not None:
        sweep = return_sweep(policy, deployment,
                             initial_returns(data["train"], data["label"], return_quantiles),
                             envs, episodes, rollout)
        scores["return_sweep"] = json_ready(sweep_record(sweep))
        _log_return_sweep(out_path.parent, sweep)
    write_json_atomic(out_path, scores)
    print(f"arp evaluate: wrote {out_path}")
    return scores


def _print_scores(name: str, metrics: dict[str, float]) -> None:
    ended = ", ".join(f"{k.split('/outcome/')[1].replace('_', ' ')} {v:.3f}"
                      for k, v in metrics.items() if k.startswith(f"{name}/outcome/"))
    print(f"arp evaluate: {name}: success {metrics[f'{name}/success_rate']:.3f}, "
          f"expert-normalized {metrics[f'{name}/expert_normalized_score']:.3f}, "
          f"length {metrics[f'{name}/episode_length']:.1f}, goal misgeneralization "
          f"{rate_text(metrics[f'{name}/goal_misgeneralization'])}"
          + (f"; ended: {ended}" if ended else ""))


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
                save_figure_atomic(reward_curves_figure(recorded, name),
                                   folder / f"reward_curves_{name}.png")


def _log_return_sweep(folder: Path, sweep: dict[str, list[SweepPoint]]) -> None:
    """The sweep's span per env (printed, and a TensorBoard scalar) and its figure,
    ``return_sweep.png`` and TensorBoard's ``return_sweep`` image."""
    from torch.utils.tensorboard import SummaryWriter

    from arp_lightning.evaluation.scores import log_scalars

    for name, points in sweep.items():
        print(f"arp evaluate: return sweep {name}: {span_text(points)}")
    figure = sweep_figure(sweep)
    with SummaryWriter(str(folder / "evaluation")) as writer:
        log_scalars(writer, {f"return_sweep/{name}/success_span": success_span(points)
                             for name, points in sweep.items()})
        writer.add_figure("return_sweep", figure, close=False)
    save_figure_atomic(figure, folder / "return_sweep.png")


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
    out: str | None = None,
    device: str = "cpu",
    rollout: RolloutSettings = DEFAULT_ROLLOUT,
) -> dict[str, Any]:
    """Cycle-consistency of a checkpoint's hidden states on test levels (paper, Table 3),
    with the compared steps on the first two principal components (``projection``: per
    trajectory its level, outcome and points), the section 4.5 picture.

    Args:
        ckpt: a checkpoint written by ``arp fit``.
        env: the Gymnasium id to play (the paper: the test env).
        levels: how many levels (the paper: 10).
        attempts: sampled rollouts per level, to find a success and a failure on each.
        last_steps: steps at the end of each trajectory that are compared (the paper: 10).
        quantile: target return quantile, as in ``arp evaluate``.
        out: results JSON (default: ``<run>/cycle_consistency.json``).
        device: torch device.
        rollout: how the policy is played, as in ``arp evaluate`` (the expert gives the
            goal frames of goal-conditioned policies).

    Returns:
        The table, as written to ``out``.
    """
    policy, data = load_policy(ckpt, device)
    deployment = Deployment.from_store(policy, data["train"], data["label"], quantile)
    table, trajectories = policy_cycle_consistency(policy, deployment, env, levels, attempts,
                                                   last_steps, rollout)
    out_path = Path(out) if out else _run_dir(ckpt) / "cycle_consistency.json"
    written = json_ready({**table, "ckpt": str(ckpt), "env": env, "seed": rollout.seed,
                          "projection": hidden_state_projection(trajectories, last_steps)})
    write_json_atomic(out_path, written)
    _log_scalars(out_path.parent / "evaluation", {f"cycle/{k}": v for k, v in table.items()})
    for key, value in table.items():
        print(f"arp cycle: {key}: {value:.1f}")
    print(f"arp cycle: wrote {out_path}")
    return written


@stage("return-sensitivity")
def return_sensitivity(ckpt: str, windows: int = 1024, seed: int = 0, out: str | None = None,
                       device: str = "cpu") -> dict[str, Any]:
    """How far a return-conditioned policy's action moves with its return-to-go (R_t).

    Measured on its validation windows (section 3.2;
    :mod:`arp_lightning.evaluation.return_sensitivity`).

    Args:
        ckpt: a checkpoint written by ``arp fit`` of a policy conditioned on the return.
        windows: validation windows compared (fewer where the store has fewer).
        seed: draws the windows and the other windows whose returns and frames are swapped in.
        out: results JSON (default: ``<run>/return_sensitivity.json``); TensorBoard scalars
            go beside it.
        device: torch device.

    Returns:
        ``{permuted, shifted, frame}`` -> ``{tv, argmax_changed}`` (``{l2}`` for continuous
        actions), as written to ``out``.
    """
    policy, data = load_policy(ckpt, device)
    check_reads_return(policy, ckpt, "ckpt", "the return sensitivity")
    measured = sensitivity(policy, data, windows, seed)
    out_path = Path(out) if out else _run_dir(ckpt) / "return_sensitivity.json"
    write_json_atomic(out_path, {**measured, "ckpt": str(ckpt), "windows": windows,
                                 "seed": seed})
    _log_scalars(out_path.parent / "evaluation",
                 {f"return_sensitivity/{kind}/{k}": v for kind, metrics in measured.items()
                  for k, v in metrics.items()})
    for kind, metrics in measured.items():
        print(f"arp return-sensitivity: {kind}: "
              + ", ".join(f"{k} {v:.3f}" for k, v in metrics.items()))
    print(f"arp return-sensitivity: wrote {out_path}")
    return measured
