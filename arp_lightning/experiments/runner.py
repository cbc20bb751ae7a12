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
"""

from __future__ import annotations

import inspect
import time
from functools import wraps
from pathlib import Path
from typing import Any

from arp_lightning.registry import stage

DEFAULT_TASKS = {"Maze I": {"data": "configs/maze_i/data.yaml",
                            "finetune": "configs/maze_i/finetune.yaml"}}
DEFAULT_METHODS = {"ARP-DT": "configs/maze_i/arp_dt.yaml",
                   "ARP-DT+": "configs/maze_i/arp_dt_plus.yaml",
                   "InstructRL": "configs/maze_i/instructrl.yaml"}
DEFAULT_EPISODES = {"train": 400, "val": 20, "test": 20}


@stage("experiment")
def experiment(
    tasks: dict[str, dict[str, Any]] | None = None,
    methods: dict[str, str | dict[str, Any]] | None = None,
    only_methods: list[str] | None = None,
    only_tasks: list[str] | None = None,
    labels: dict[str, dict[str, Any]] | None = None,
    orderings: list[dict[str, Any]] | None = None,
    title: str = "Results",
    notes: str = "",
    out_dir: str = "runs/quickstart",
    data_dir: str = "data/quickstart",
    ledger_dir: str | None = None,
    scale: str | None = None,
    episodes: dict[str, int] | None = None,
    mini_clip_checkpoint: str | None = None,
    seeds: list[int] | None = None,
    finetune_epochs: int = 2,
    max_epochs: int = 3,
    max_steps: int | None = None,
    fit_overrides: dict[str, Any] | None = None,
    checkpoint_every: int = 500,
    num_workers: int = 0,
    eval_episodes: int = 30,
    eval_batch_size: int = 30,
    eval_env_kwargs: dict[str, Any] | None = None,
    cycle: dict[str, Any] | None = None,
    reward_map_levels: int = 0,
    accelerator: str = "cpu",
    cache_dir: str | None = "runs/cache/expert",
    jobs: int = 2,
    torch_threads: int = 1,
    launcher: dict[str, Any] | str = "local",
    dry_run: bool = False,
) -> None:
    """Run an experiment: tasks x methods x seeds, every stage cached, one report.

    Args:
        tasks: task name -> ``{data: <arp collect config>, finetune: <fine-tuning config>,
            envs: {train: id, test: id}, return_weight: lambda, quantile: <the target
            return's at deployment, default 0.9>, dataset: name, methods: {<method>: <its
            arp fit config(s) for this task>}, overrides: {dotted.key: value}, pretrain:
            {config: <arp fit config(s)>, into: model.init_args.<key>}, step_budget}``; tasks
            with the same data share a dataset and its agents (default: Maze I). ``pretrain``: a
            representation trained once per dataset on its train / val stores (MV-MWM's
            autoencoder on Pick Up Cup), whose final checkpoint each fit gets at ``into``.
            ``step_budget``: the task's fits run this multiple of a scale's ``max_steps``
            (default 1; a scale that budgets epochs keeps them).
        methods: method name -> its ``arp fit`` config (or a list: a config, then overlays),
            or ``{config, label, overrides, paper: {<task>: {train, test, <cycle pair>,
            source}}}`` (default: ARP-DT, ARP-DT+, InstructRL).
        only_methods: run only these of ``methods`` (e.g. the three core ones first); their
            records are the whole file's, so running all of it later redoes none of them.
        only_tasks: run only these of ``tasks`` (a session's share of a long suite), with the
            whole file's jobs and records like ``only_methods``.
        labels: label name -> ``{finetune: {dotted.key: value}}`` (CLIP-Adapters fine-tuned
            with the task's config and these overrides) and/or ``arp label`` options
            (reward, instruction, ...); ``arp`` (frozen) and ``arp_plus`` (fine-tuned) exist.
        orderings: claims to check, ``{order: "A >= B > C", metric:
            test/expert_normalized_score, tasks: [...], claim: text}``.
        title: the report's heading.
        notes: a paragraph under it (what the experiment reproduces).
        out_dir: runs and TensorBoard events (under ``<scale>/`` if given).
        data_dir: the stores, ``<data_dir>[/<scale>]/<dataset>/<split>.h5``.
        ledger_dir: the results ledger and the report, ``<ledger_dir>[/<scale>]/``
            (``jobs/<task>/<method>/seed_<n>.json``, ``report.md``); null: ``out_dir``.
        scale: the scale's name (``cpu``, ``paper``), a folder level of outputs and stores.
        episodes: demonstrations per split name for every dataset (null: each data config's,
            the paper's 500 CoinRun / 1000 Maze).
        mini_clip_checkpoint: other mini-CLIP weights for every stage; null: the shipped ones.
        seeds: training and evaluation seeds (default: [0, 1]).
        finetune_epochs: fine-tuning epochs (the paper: 20).
        max_epochs: training epochs per method (the paper: 50).
        max_steps: a budget of optimizer steps per fit instead of ``max_epochs`` (null:
            epochs).
        fit_overrides: ``{dotted.key: value}`` for every fit, under each task's and method's
            own overrides: a scale's training recipe (e.g. ``model.init_args.lr``: short
            budgets learn faster with a larger learning rate than the paper's 50 epochs;
            ``data.init_args.features``: the caches `arp label` then writes).
        checkpoint_every: with ``max_steps``, the steps between the checkpoints a stopped
            fit goes on from (with epochs: every epoch).
        num_workers: DataLoader workers; on 2 cores, loading in the training process is
            fastest.
        eval_episodes: levels per env in the evaluation (the paper: 100).
        eval_batch_size: envs stepped together in the evaluation.
        eval_env_kwargs: env keyword arguments of evaluation (e.g. max_episode_steps).
        cycle: ``arp cycle`` settings (levels, attempts, last_steps) to measure
            cycle-consistency on each task's test env; null skips it.
        reward_map_levels: levels per env of each task's reward maps (0 skips them).
        accelerator: the trainer's accelerator (``auto`` uses a GPU where there is one;
            evaluation follows it).
        cache_dir: where the expert's results per level set are cached.
        jobs: jobs going on at once, each in its own process with its own log; on a GPU
            machine several fits share the GPU.
        torch_threads: intra-op threads per job (a job running alone gets
            ``jobs * torch_threads``).
        launcher: where the jobs run: ``local`` (this machine's pool of ``jobs`` processes),
            ``submitit`` or ``{name: submitit, cluster: slurm | local, partition, timeout_min,
            gpus_per_node, cpus_per_task, mem_gb, array_parallelism, folder}`` (SLURM jobs,
            or submitit's local processes; the jobs ready together as one job array;
            defaults: 240 minutes, 1 GPU and ``torch_threads`` CPUs per job, ``jobs`` jobs
            in flight, submitit's files in ``<out_dir>/submitit``). Results meet in the
            ledger either way.
        dry_run: print the jobs and which are already cached, run nothing.
    """
    return run_experiment(dict(locals()), "experiment")


def _quickstart(**settings: Any) -> None:
    return run_experiment(settings, "quickstart")


quickstart = wraps(experiment)(_quickstart)
quickstart.__doc__ = ("Maze I end to end on CPU: collect, label, fine-tune, train ARP-DT(+) and "
                      "InstructRL, report (`arp experiment` on configs/quickstart.yaml).\n"
                      + experiment.__doc__.split("\n", 1)[1])
stage("quickstart")(quickstart)


def run_experiment(settings: dict[str, Any], command: str) -> None:
    """Plan the jobs, run them phase by phase (or list them), then write the report."""
    from arp_lightning.experiments.spec import (
        check_orderings,
        parse_labels,
        parse_methods,
        parse_tasks,
        select_methods,
        select_tasks,
    )
    from arp_lightning.launchers import parse_launcher
    from arp_lightning.store import StoreLock

    defaults = {k: p.default for k, p in inspect.signature(experiment).parameters.items()}
    a = {**defaults, **settings}
    for field in ("jobs", "torch_threads", "checkpoint_every", "max_steps"):
        if a[field] is not None and a[field] < 1:
            raise ValueError(f"{field} must be at least 1, got {a[field]}")
    prefix = f"arp {command}"
    started = time.time()
    out, data = Path(a["out_dir"]), Path(a["data_dir"])
    ledger = Path(a["ledger_dir"]) if a["ledger_dir"] is not None else out
    if a["scale"]:
        out, data, ledger = out / a["scale"], data / a["scale"], ledger / a["scale"]
    episodes = a["episodes"] if a["tasks"] else a["episodes"] or DEFAULT_EPISODES
    tasks = parse_tasks(a["tasks"] or DEFAULT_TASKS, data, episodes)
    methods = parse_methods(a["methods"] or DEFAULT_METHODS, tasks, a["fit_overrides"])
    check_orderings(a["orderings"], [m.name for task in tasks for m in methods[task.name]],
                    [t.name for t in tasks])
    # the whole file, which the report covers wherever the ledger has its results
    whole = (tasks, methods, parse_labels(a["labels"], [m for t in tasks for m in methods[t.name]],
                                          tasks))
    tasks = select_tasks(tasks, a["only_tasks"])
    methods = select_methods({t.name: methods[t.name] for t in tasks}, a["only_methods"])
    every_method = [m for task in tasks for m in methods[task.name]]
    labels = parse_labels(a["labels"], every_method, tasks)
    launcher = parse_launcher(a["launcher"], out / "submitit")
    lock = StoreLock([] if a["dry_run"] else dict.fromkeys([out, ledger]), exclusive=True)
    for folder in lock.paths:  # two experiments never write one folder at once
        folder.parent.mkdir(parents=True, exist_ok=True)
    with lock:
        _run(a, tasks, methods, labels, whole, launcher, out, ledger, prefix)
    if not a["dry_run"]:
        print(f"{prefix}: done in {time.time() - started:.0f} s; report {ledger / 'report.md'}, "
              f"TensorBoard: tensorboard --logdir {out}")


def _run(a: dict[str, Any], tasks: list, methods: dict[str, list], labels: list, whole: tuple,
         launcher: Any, out: Path, ledger: Path, prefix: str) -> None:
    """Plan the experiment's jobs and list them (``dry_run``), or run them and report on the
    ``whole`` file (its tasks, methods and labels): every run the ledger has."""
    from arp_lightning.encoder import build_encoder
    from arp_lightning.experiments.ledger import Ledger
    from arp_lightning.experiments.plan import Settings, build_plan, with_mini_clip
    from arp_lightning.pipeline import Pipeline, dry_run_lines

    seeds = a["seeds"] if a["seeds"] is not None else [0, 1]
    encoder = with_mini_clip({"name": "mini_clip"}, a["mini_clip_checkpoint"])
    s = Settings(out, Ledger(ledger), a["mini_clip_checkpoint"], seeds, a["finetune_epochs"],
                 a["max_epochs"], a["max_steps"], a["checkpoint_every"], a["num_workers"],
                 a["eval_episodes"], a["eval_batch_size"], a["eval_env_kwargs"], a["cycle"],
                 a["reward_map_levels"], a["accelerator"], a["cache_dir"],
                 build_encoder(encoder).fingerprint, launcher.slots(a["jobs"]))
    plan = build_plan(tasks, methods, labels, s)
    total = len(plan.phases) + 1
    phases = [(f"[{i}/{total}] {title}", phase) for i, (title, phase) in enumerate(plan.phases, 1)]
    pipeline = Pipeline(prefix, a["jobs"], a["torch_threads"], launcher)
    pipeline.prune(plan.jobs)
    if a["dry_run"]:
        print("\n".join(dry_run_lines(pipeline, phases)))
        to_run = sum(pipeline.state(job) == "to run" for job in plan.jobs)
        print(f"{prefix}: dry run: {len(plan.jobs)} jobs, {len(plan.jobs) - to_run} cached, "
              f"recorded or not needed, {to_run} to run; report {ledger / 'report.md'}")
        return
    try:
        for title, phase in phases:
            print(f"{prefix} {title}")
            pipeline.run(phase)
    finally:
        pipeline.close()
    print(f"{prefix} [{total}/{total}] results")
    print(write_report(build_plan(*whole, s), ledger, a))


def write_report(plan: Any, folder: Path, a: dict[str, Any]) -> str:
    """The report of a plan into ``folder``, made from the ledger's records alone (runs and
    reward maps without one, e.g. tasks another ``only_tasks`` share will run, are left out);
    returns the per-task tables."""
    from arp_lightning.experiments.report import RewardMap, SeedRun, experiment_report
    from arp_lightning.pipeline import lineage

    def recorded(job) -> dict[str, Any]:
        return job.record.load(lineage(job))

    runs: dict[str, dict[str, list[SeedRun]]] = {}
    paper = {}
    for run in plan.runs:
        evaluation = recorded(run.evaluate)
        if evaluation is None:
            continue
        cycle = recorded(run.cycle) if run.cycle is not None else None
        runs.setdefault(run.task.name, {}).setdefault(run.method.name, []).append(
            SeedRun(run.seed, evaluation["scores"], cycle["table"] if cycle else None))
        paper[run.method.name] = run.method.paper
    reward_maps: dict[str, dict[str, RewardMap]] = {}
    for task, maps in plan.reward_maps.items():
        for label, job in maps.items():
            result = recorded(job)
            if result is None:
                continue
            reward_maps.setdefault(task, {})[label] = RewardMap(result["figures"],
                                                                job.record.images(result))
    return experiment_report(folder, runs, paper, a["orderings"], reward_maps, a["title"],
                             a["notes"])
