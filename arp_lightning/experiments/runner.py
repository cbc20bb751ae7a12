"""``arp experiment`` (and ``arp quickstart``, the same runner on configs/quickstart.yaml):
tasks x methods x seeds, end to end, every stage cached, then one report.

Per task (paper, section 4): collect expert demonstrations, label them with the multimodal
reward (section 3.1), fine-tune CLIP-Adapters and relabel for the "+" methods (section 3.3),
fit every method with every seed, evaluate on the task's train and test envs (section 4.1),
optionally measure cycle-consistency (section 4.5) and reward maps, then write the report.
Jobs run ``jobs`` at a time in worker processes (or as a cluster's jobs: ``launcher``); a
killed run resumes with what had not finished; ``--dry_run`` lists the jobs and which are
cached. Evaluations, cycle-consistency and reward maps keep their results in the
experiment's ledger (:mod:`~arp_lightning.experiments.ledger`), from which alone the report
is made: a job recorded there is done even on a machine with none of the runs and stores.
The settings are one :class:`~arp_lightning.experiments.config.ExperimentConfig`.
"""

from __future__ import annotations

import time
from typing import Any

from arp_lightning.experiments.config import ExperimentConfig
from arp_lightning.experiments.design import Experiment, declared, selected
from arp_lightning.experiments.plan import Plan, build_plan
from arp_lightning.experiments.stage_jobs import Context
from arp_lightning.registry import stage


@stage("experiment")
def experiment(config: ExperimentConfig) -> None:
    """Run an experiment: tasks x methods x seeds, every stage cached, one report."""
    run_experiment(config, "experiment")


@stage("quickstart")
def quickstart(config: ExperimentConfig) -> None:
    """Maze I end to end on CPU: collect, label, fine-tune, train ARP-DT(+) and InstructRL,
    report (`arp experiment` on configs/quickstart.yaml)."""
    run_experiment(config, "quickstart")


# the config file its settings start from (read by arp_lightning/cli.py's run_stage)
quickstart.default_config = "configs/quickstart.yaml"


def run_experiment(config: ExperimentConfig, command: str) -> None:
    """Plan the jobs, run them phase by phase (or list them), then write the report."""
    from arp_lightning.launchers import parse_launcher
    from arp_lightning.store import StoreLock

    prefix = f"arp {command}"
    started = time.time()
    whole = declared(config)  # the whole file, which the report covers
    chosen = selected(whole, config)
    out, ledger = config.run_folder, config.ledger_folder
    launcher = parse_launcher(config.launcher, out / "submitit")
    written = [] if config.dry_run else [ledger] if config.report_only else [out, ledger]
    lock = StoreLock(dict.fromkeys(written), exclusive=True)
    for folder in lock.paths:  # two experiments never write one folder at once
        folder.parent.mkdir(parents=True, exist_ok=True)
    with lock:
        _run(config, chosen, whole, launcher, prefix)
    if not config.dry_run:
        print(f"{prefix}: done in {time.time() - started:.0f} s; report {ledger / 'report.md'}, "
              f"TensorBoard: tensorboard --logdir {out}")


def _run(config: ExperimentConfig, chosen: Experiment, whole: Experiment, launcher: Any,
         prefix: str) -> None:
    """Plan the ``chosen`` share of the experiment's jobs and list them (``dry_run``), or run
    them and report on the ``whole`` file: every run the ledger has (``report_only``: the
    report alone)."""
    from arp_lightning.pipeline import Pipeline, dry_run_lines

    ctx = Context.of(config, launcher.slots(config.jobs))
    if config.report_only:
        print(write_report(build_plan(whole, ctx), config))
        return
    plan = build_plan(chosen, ctx, whole)
    total = len(plan.phases) + 1
    phases = [(f"[{i}/{total}] {title}", phase) for i, (title, phase) in enumerate(plan.phases, 1)]
    pipeline = Pipeline(prefix, config.jobs, config.torch_threads, launcher)
    pipeline.prune(plan.jobs)
    report = config.ledger_folder / "report.md"
    if config.dry_run:
        print("\n".join(dry_run_lines(pipeline, phases)))
        to_run = sum(pipeline.state(job) == "to run" for job in plan.jobs)
        print(f"{prefix}: dry run: {len(plan.jobs)} jobs, {len(plan.jobs) - to_run} cached, "
              f"recorded or not needed, {to_run} to run; report {report}")
        return
    try:
        for title, phase in phases:
            print(f"{prefix} {title}")
            pipeline.run(phase)
    finally:
        pipeline.close()
    print(f"{prefix} [{total}/{total}] results")
    print(write_report(build_plan(whole, ctx), config))


def write_report(plan: Plan, config: ExperimentConfig) -> str:
    """The report of a plan into the ledger's folder, made from the ledger's records alone
    (runs and reward maps without one, e.g. tasks another ``only_tasks`` share will run, are
    left out); returns the per-task tables."""
    from arp_lightning.experiments.report import RewardMap, SeedRun, experiment_report
    from arp_lightning.pipeline import lineage

    def recorded(job) -> dict[str, Any]:
        return job.record.load(lineage(job))

    runs: dict[str, dict[str, list[SeedRun]]] = {}
    paper = {}
    for run in plan.runs:
        evaluations = {name: recorded(job) for name, job in run.evaluations.items()}
        if None in evaluations.values():
            continue
        scores = task_scores({name: e["scores"] for name, e in evaluations.items()})
        cycle = recorded(run.cycle) if run.cycle is not None else None
        sensitivity = recorded(run.sensitivity) if run.sensitivity is not None else None
        runs.setdefault(run.task.name, {}).setdefault(run.method.name, []).append(
            SeedRun(run.seed, scores, cycle["table"] if cycle else None,
                    sensitivity["sensitivity"] if sensitivity else None))
        paper[run.method.name] = run.method.paper
    reward_maps: dict[str, dict[str, RewardMap]] = {}
    for task, maps in plan.reward_maps.items():
        for label, mapped in maps.items():
            results = [(job, envs, recorded(job)) for job, envs in mapped]
            if any(result is None for _, _, result in results):
                continue
            parts = [RewardMap(result["figures"], job.record.images(result)).only(envs)
                     for job, envs, result in results]
            reward_maps.setdefault(task, {})[label] = RewardMap(
                {env: f for part in parts for env, f in part.figures.items()},
                [image for part in parts for image in part.images])
    recorded_jobs = [job for job in plan.jobs if job.record is not None]
    costs = [entry for job in recorded_jobs if (entry := job.record.entry(lineage(job)))]
    return experiment_report(config.ledger_folder, runs, paper, config.orderings, reward_maps,
                             config.title, config.notes, plan.diagnostic_methods, costs)


def task_scores(played: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """A task's scores from the evaluations that played its envs (``played[env name]``, one
    of them shared with another task): each env's entries (``<env>/...``, its
    ``return_sweep``) from the evaluation that played it, the rest (checkpoint, seed, target
    return), which the evaluations share, from the first."""
    first = next(iter(played.values()))
    scores = {k: v for k, v in first.items() if "/" not in k and k != "return_sweep"}
    sweep = {}
    for name, evaluation in played.items():
        scores.update({k: v for k, v in evaluation.items() if k.startswith(f"{name}/")})
        if name in evaluation.get("return_sweep", {}):
            sweep[name] = evaluation["return_sweep"][name]
    return {**scores, **({"return_sweep": sweep} if sweep else {})}
