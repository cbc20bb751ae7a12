"""An experiment's settings, parsed once: the typed config of ``arp experiment`` and ``arp
quickstart`` (the same runner, whose defaults are configs/quickstart.yaml).

Its fields are the YAML file's top-level keys; the command reads them with jsonargparse
(``arp experiment --help`` lists them with the text below), and a value out of range is one
line naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arp_lightning.errors import ConfigError

# The fields that count something (at least one) or may be zero.
AT_LEAST_ONE = ("finetune_epochs", "max_epochs", "max_steps", "checkpoint_every", "eval_episodes",
                "eval_batch_size", "return_sensitivity", "jobs", "torch_threads")
AT_LEAST_ZERO = ("num_workers", "reward_map_levels")


@dataclass(frozen=True)
class ExperimentConfig:
    """Run an experiment: tasks x methods x seeds, every stage cached, one report.

    Attributes:
        tasks: task name -> ``{data: <arp collect config>, fit: <arp fit config(s) under
            every method: trainer, DataModule>, finetune: <fine-tuning config>, envs: {train:
            id, test: id}, return_weight: lambda, quantile: <the target return's at
            deployment, default 0.9>, dataset: name, methods: {<method>: <overlay(s) over
            its configs on this task>}, overrides: {dotted.key: value}, pretrain:
            {config: <arp fit config(s)>, into: model.init_args.<key>}, step_budget,
            score_expert}``; tasks with the same data share a dataset and its agents.
            ``pretrain``: a representation trained once per dataset on its train / val stores
            (MV-MWM's autoencoder on Pick Up Cup), whose final checkpoint each fit gets at
            ``into``. ``step_budget``: the task's fits run this multiple of a scale's
            ``max_steps`` (default 1; a scale that budgets epochs keeps them).
            ``score_expert``: the expert whose success on the same levels normalizes the
            scores and plays the reward maps (default: the data config's; the exact planner
            where the demonstrations are an RL agent's).
        methods: method name -> its ``arp fit`` config (or a list: a config, then overlays),
            or ``{config, label, overrides, paper: {<task>: {train, test, <cycle pair>,
            source}}}``.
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
        seeds: training and evaluation seeds.
        finetune_epochs: fine-tuning epochs (the paper: 20).
        max_epochs: training epochs per method (the paper: 50).
        max_steps: a budget of optimizer steps per fit instead of ``max_epochs`` (null:
            epochs).
        fit_overrides: ``{dotted.key: value}`` for every fit, under each task's and method's
            own overrides: a scale's training recipe (e.g. ``model.init_args.optim.lr``: short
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
        return_sweep: target-return quantiles (e.g. ``[0.1, 0.5, 0.9, 1.0]``): the
            evaluations of return-conditioned methods (ARP-DT(+), GC-DT, ARP-RSSM) also play
            their levels once per quantile with R_0 = that quantile of the training returns
            (``arp evaluate --return_quantiles``, section 3.2), and the report shows success
            against R_0; methods without a return (InstructRL, GC-InstructRL, BC) are not
            swept. Null: no sweep.
        return_sensitivity: validation windows on which each return-conditioned agent's
            action is compared under another window's return-to-go (``arp
            return-sensitivity``, section 3.2): whether the reward can reach the action at
            all. The report tables it and puts it beside every ordering that fails. Null
            skips it.
        reward_map_levels: levels per env of each task's reward maps (0 skips them).
        accelerator: the trainer's accelerator (``auto`` uses a GPU where there is one;
            evaluation follows it).
        cache_dir: where the expert's results per level set are cached.
        jobs: jobs going on at once, each in its own process with its own log; on a GPU
            machine several fits share the GPU.
        torch_threads: intra-op threads per job, whatever runs beside it (the count changes
            a CPU fit's sums: one count keeps a job's result however it was scheduled).
        launcher: where the jobs run: ``local`` (this machine's pool of ``jobs`` processes),
            ``submitit`` or ``{name: submitit, cluster: slurm | local, partition, timeout_min,
            gpus_per_node, cpus_per_task, mem_gb, array_parallelism, folder}`` (SLURM jobs,
            or submitit's local processes; the jobs ready together as one job array;
            defaults: 240 minutes, 1 GPU and ``torch_threads`` CPUs per job, ``jobs`` jobs
            in flight, submitit's files in ``<out_dir>/submitit``). Results meet in the
            ledger either way.
        dry_run: print the jobs and which are already cached, run nothing.
        report_only: run nothing and write the report from the ledger's records (a suite's
            report mid-way, or after the report's code changed).
    """

    tasks: dict[str, dict[str, Any]] | None = None
    methods: dict[str, str | list[str] | dict[str, Any]] | None = None
    only_methods: list[str] | None = None
    only_tasks: list[str] | None = None
    labels: dict[str, dict[str, Any]] | None = None
    orderings: list[dict[str, str | list[str]]] | None = None
    title: str = "Results"
    notes: str = ""
    out_dir: str = "runs/quickstart"
    data_dir: str = "data/quickstart"
    ledger_dir: str | None = None
    scale: str | None = None
    episodes: dict[str, int] | None = None
    mini_clip_checkpoint: str | None = None
    seeds: list[int] = field(default_factory=lambda: [0, 1])
    finetune_epochs: int = 2
    max_epochs: int = 3
    max_steps: int | None = None
    fit_overrides: dict[str, Any] | None = None
    checkpoint_every: int = 500
    num_workers: int = 0
    eval_episodes: int = 30
    eval_batch_size: int = 30
    eval_env_kwargs: dict[str, Any] | None = None
    cycle: dict[str, Any] | None = None
    return_sweep: list[float] | None = None
    return_sensitivity: int | None = None
    reward_map_levels: int = 0
    accelerator: str = "cpu"
    cache_dir: str | None = "runs/cache/expert"
    jobs: int = 2
    torch_threads: int = 1
    launcher: dict[str, Any] | str = "local"
    dry_run: bool = False
    report_only: bool = False

    def __post_init__(self) -> None:
        for name, least in [*((n, 1) for n in AT_LEAST_ONE), *((n, 0) for n in AT_LEAST_ZERO)]:
            value = getattr(self, name)
            if value is not None and value < least:
                raise ConfigError(f"{name} must be at least {least}, got {value}")
        if not self.seeds:
            raise ConfigError("seeds: give at least one seed, e.g. [0, 1]")
        if self.return_sweep is not None:
            from arp_lightning.evaluation.return_sweep import sweep_quantiles

            sweep_quantiles(self.return_sweep, "return_sweep")

    def _scaled(self, folder: str) -> Path:
        return Path(folder) / self.scale if self.scale else Path(folder)

    @property
    def run_folder(self) -> Path:
        """Where the runs go: ``<out_dir>[/<scale>]``."""
        return self._scaled(self.out_dir)

    @property
    def store_folder(self) -> Path:
        """Where the stores go: ``<data_dir>[/<scale>]``."""
        return self._scaled(self.data_dir)

    @property
    def ledger_folder(self) -> Path:
        """Where the records and the report go: ``<ledger_dir or out_dir>[/<scale>]``."""
        return self._scaled(self.ledger_dir if self.ledger_dir is not None else self.out_dir)
