"""What an experiment file declares, checked and resolved: datasets, tasks, methods, labels.

A **task** (paper, section 4.1) is a training dataset plus the envs its agents are scored
on; tasks that train on the same demonstrations (CoinRun and CoinRun-bluegem; Maze II and
Maze III, section 4.3) share one dataset, and so one set of fitted agents. A task's ``fit``
config holds what its fits share (trainer, DataModule); a **method** is one ``arp fit``
config, or a config and overlays, composed in order over it (the runner sets the data paths,
the training instruction and the task's lambda), and then the overlays a task names for the
method (``tasks.<task>.methods``: CoinRun's, the paper's augmentation). A **label** is
one way of computing rewards and returns on a dataset: with the frozen encoder, with
CLIP-Adapters fine-tuned by the task's fine-tuning config (section 3.3), with another reward
or text. Every mistake is one line naming the field.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from arp_lightning.configs import resolve_config
from arp_lightning.errors import ConfigError, check_fields, describe_yaml_error, did_you_mean
from arp_lightning.experiments.orderings import parse_order
from arp_lightning.registry import EXPERTS, RegistryError

BASE_LABEL = "arp"  # always made; it also writes the feature caches the methods read
TARGET_QUANTILE = 0.9  # the target return at deployment: this quantile of the training returns
TASK_FIELDS = ("data", "dataset", "envs", "fit", "finetune", "pretrain", "return_weight",
               "quantile", "methods", "overrides", "step_budget", "score_expert")
PRETRAIN_FIELDS = ("config", "into")
METHOD_FIELDS = ("config", "label", "overrides", "paper")


def slug(name: str) -> str:
    """A folder name for a method or task name: ``ARP-DT+`` -> ``arp_dt_plus``,
    ``ARP-DT (oracle, unshifted)`` -> ``arp_dt_oracle_unshifted``."""
    out = re.sub(r"[()]", "", name.lower().replace("+", "_plus"))
    return "_".join(part for part in re.split(r"[^a-z0-9]+", out) if part)


def _resolved(path: str, field_name: str) -> str:
    """The config file ``path`` as given, else the shipped copy (:func:`resolve_config`)."""
    try:
        return str(resolve_config(path))
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{field_name}: {exc}") from None


def _read_yaml(path: str, field_name: str) -> dict[str, Any]:
    path = _resolved(path, field_name)
    try:
        loaded = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{field_name}: {describe_yaml_error(Path(path), exc)}") from None
    if not isinstance(loaded, dict):
        raise ConfigError(f"{field_name}: {path} is not a YAML mapping")
    return loaded


@dataclass(frozen=True)
class Dataset:
    """Expert demonstrations of one training env: ``<dir>/<split>.h5``; ``keep_failures``
    and ``max_length`` as the collect config's (the episodes the expert failed are stored
    too; the length cap of a kept success)."""

    name: str
    dir: Path
    env: str
    expert: Any
    env_kwargs: dict[str, Any]
    splits: dict[str, dict[str, Any]]
    keep_failures: bool = False
    max_length: int | None = None

    @property
    def slug(self) -> str:
        """The dataset's folder name, under the stores' and the runs' folders."""
        return self.dir.name

    def store(self, split: str) -> str:
        return str(self.dir / f"{split}.h5")

    @property
    def stores(self) -> list[str]:
        """The store paths, training split first (its minimum reward scales all labels)."""
        return [self.store(s) for s in sorted(self.splits, key=lambda s: s != "train")]


@dataclass(frozen=True)
class Pretrain:
    """A representation pretrained once per dataset before its policies are fit (MV-MWM's
    multi-view masked autoencoder under the world models, appendix D): the ``arp fit``
    config(s) that train it on the dataset's train / val stores, and the dotted key of each
    of the task's fits that receives its final checkpoint."""

    configs: tuple[str, ...]
    into: str


@dataclass(frozen=True)
class Task:
    """``fit``: the configs every fit on the task starts from (trainer, DataModule), before
    the method's; ``methods``: overlays after a method's own configs; ``quantile``: the target
    return's quantile at deployment (the paper's 0.9; 0.5 on RLBench, appendix D);
    ``score_expert``: the expert that normalizes the scores, where it is not the
    demonstrations' own."""

    name: str
    dataset: Dataset
    envs: dict[str, str]
    finetune: str | None
    return_weight: float | None
    overrides: dict[str, Any]
    methods: dict[str, tuple[str, ...]] = field(default_factory=dict)
    quantile: float = TARGET_QUANTILE
    pretrain: Pretrain | None = None
    step_budget: float = 1.0
    fit: tuple[str, ...] = ()
    score_expert: Any = None

    @property
    def slug(self) -> str:
        return slug(self.name)

    @property
    def scoring_expert(self) -> Any:
        """The expert whose success on the scored levels normalizes the scores."""
        return self.dataset.expert if self.score_expert is None else self.score_expert


@dataclass(frozen=True)
class Method:
    """``configs``: the task's fit configs, the method's and the task's overlays for it,
    composed in order."""

    name: str
    configs: tuple[str, ...]
    label: str
    model: dict[str, Any]
    data: dict[str, Any]
    overrides: dict[str, Any]
    paper: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def slug(self) -> str:
        return slug(self.name)

    @property
    def reads_return(self) -> bool:
        """Whether its policy is conditioned on the return R_t (ARP-DT(+), GC-DT,
        ARP-RSSM), not on text or nothing (InstructRL, GC-InstructRL, BC)."""
        return self.model.get("conditioning", "return") == "return"


@dataclass(frozen=True)
class Label:
    """``finetune``: overrides of the task's fine-tuning config (None: the frozen encoder);
    ``options``: ``arp label`` arguments (reward, instruction, gamma, ...)."""

    name: str
    finetune: dict[str, Any] | None
    options: dict[str, Any]

    @property
    def diagnostic(self) -> bool:
        """Its reward reads the env's privileged state (the oracle): no frame reward to map,
        and reports mark the methods trained on it."""
        from arp_lightning.reward import build_reward

        reward = self.options.get("reward")
        return reward is not None and getattr(build_reward(reward), "diagnostic", False)


def dataset_of(entry: dict[str, Any], where: str, data_dir: Path,
               episodes: dict[str, int] | None) -> Dataset:
    """The dataset a task entry trains on: its collect config, with ``episodes`` per split."""
    if "data" not in entry:
        raise ConfigError(f"{where}.data: missing; give an `arp collect` config "
                          "(e.g. configs/tasks/maze_i/data.yaml)")
    data = _read_yaml(entry["data"], f"{where}.data")
    for key in ("env", "expert", "splits"):
        if key not in data:
            raise ConfigError(f"{where}.data: {entry['data']} has no '{key}'")
    for split in ("train", "val"):
        if split not in data["splits"]:
            raise ConfigError(f"{where}.data: {entry['data']} has no '{split}' split (training "
                              "and validation demonstrations)")
    name = entry.get("dataset") or Path(data.get("out_dir", entry["data"])).name
    splits = {split: {**value, "episodes": (episodes or {}).get(split, value["episodes"])}
              for split, value in data["splits"].items()}
    return Dataset(name, data_dir / slug(name), data["env"], data["expert"],
                   dict(data.get("env_kwargs") or {}), splits, bool(data.get("keep_failures")),
                   data.get("max_length"))


def parse_tasks(tasks: dict[str, dict[str, Any]], data_dir: Path,
                episodes: dict[str, int] | None) -> list[Task]:
    if not tasks:
        raise ConfigError("tasks: give at least one task, e.g. {Maze I: {data: "
                          "configs/tasks/maze_i/data.yaml}}")
    out, datasets = [], {}
    for name, entry in tasks.items():
        where = f"tasks.{name}"
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: expected a mapping with at least 'data'")
        check_fields(entry, TASK_FIELDS, where)
        dataset = dataset_of(entry, where, data_dir, episodes)
        if datasets.setdefault(dataset.name, dataset) != dataset:
            raise ConfigError(f"{where}: dataset '{dataset.name}' is collected with other "
                              "settings by another task; give this one its own `dataset` name")
        envs = entry.get("envs") or {"train": dataset.env,
                                     "test": dataset.splits.get("test", {}).get("env")}
        for env_name, env_id in envs.items():
            if not env_id:
                raise ConfigError(f"{where}.envs.{env_name}: no env id (give envs)")
        finetune = entry.get("finetune")
        if finetune is not None:
            finetune = _resolved(finetune, f"{where}.finetune")
        fit = _configs(entry["fit"], f"{where}.fit") if "fit" in entry else ()
        for path in fit:
            _read_yaml(path, f"{where}.fit")
        methods = {method: _configs(configs, f"{where}.methods.{method}")
                   for method, configs in (entry.get("methods") or {}).items()}
        quantile = entry.get("quantile", TARGET_QUANTILE)
        if not (isinstance(quantile, (int, float)) and 0.0 <= quantile <= 1.0):
            raise ConfigError(f"{where}.quantile: expected a number in [0, 1], got {quantile!r}")
        budget = entry.get("step_budget", 1.0)
        if isinstance(budget, bool) or not (isinstance(budget, (int, float)) and budget > 0):
            raise ConfigError(f"{where}.step_budget: expected a positive multiple of the "
                              f"scale's max_steps, got {budget!r}")
        score_expert = entry.get("score_expert")
        if score_expert is not None:
            _check_expert(score_expert, f"{where}.score_expert")
        out.append(Task(name, dataset, dict(envs), finetune, entry.get("return_weight"),
                        dict(entry.get("overrides") or {}), methods, quantile,
                        _pretrain(entry.get("pretrain"), f"{where}.pretrain"), float(budget),
                        fit, score_expert))
    return out


def _check_expert(spec: Any, where: str) -> None:
    """``spec`` names a registered expert (a name, or ``{name: ..., <kwargs>}``)."""
    try:
        EXPERTS.get(spec.get("name") if isinstance(spec, dict) else spec)
    except RegistryError as err:
        raise ConfigError(f"{where}: {err}") from None


def _pretrain(entry: Any, where: str) -> Pretrain | None:
    """``{config: <arp fit config(s)>, into: model.init_args.<key>}``, or None."""
    if entry is None:
        return None
    expected = "{config: <arp fit config>, into: model.init_args.<key>}"
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected {expected}, got {entry!r}")
    check_fields(entry, PRETRAIN_FIELDS, where)
    if "config" not in entry or "into" not in entry:
        raise ConfigError(f"{where}: expected {expected}, got {entry!r}")
    configs = _configs(entry["config"], f"{where}.config")
    for path in configs:
        _read_yaml(path, f"{where}.config")
    into = entry["into"]
    if not isinstance(into, str) or not into.startswith("model.init_args."):
        raise ConfigError(f"{where}.into: expected a key of the fits' model, "
                          f"model.init_args.<key>, got {into!r}")
    return Pretrain(configs, into)


def _configs(given: Any, where: str) -> tuple[str, ...]:
    """An ``arp fit`` config file, or a list of them (a config, then overlays), each where
    :func:`resolve_config` finds it."""
    files = [given] if isinstance(given, str) else given
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise ConfigError(f"{where}: expected an `arp fit` config file or a list of them (a "
                          f"config, then overlays), got {given!r}")
    return tuple(_resolved(f, where) for f in files)


def _init_args(configs: tuple[str, ...], where: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """``model.init_args`` and ``data.init_args`` of the configs composed in order."""
    model: dict[str, Any] = {}
    data: dict[str, Any] = {}
    for path in configs:
        config = _read_yaml(path, where)
        for key, into in (("model", model), ("data", data)):
            section = config.get(key, {})
            if not isinstance(section, dict) or not isinstance(section.get("init_args", {}), dict):
                raise ConfigError(f"{where}: {path}: {key} is not a mapping with init_args")
            into.update(section.get("init_args", {}))
    if not model or not data:
        raise ConfigError(f"{where}: {configs[0]} has no model.init_args and data.init_args")
    return model, data


def parse_methods(methods: dict[str, Any], tasks: list[Task],
                  fit_overrides: dict[str, Any] | None = None) -> dict[str, list[Method]]:
    """Per task, its methods in the file's order: each with its configs over the task's
    ``fit`` and under the task's overlays for it (``tasks.<task>.methods``), and the
    overrides of its fits: the experiment's ``fit_overrides``, then the task's, then the
    method's own."""
    if not methods:
        raise ConfigError("methods: give at least one method, e.g. {ARP-DT: "
                          "configs/methods/arp_dt.yaml}")
    specs = {}
    for name, entry in methods.items():
        where = f"methods.{name}"
        spec = {"config": entry} if isinstance(entry, str | list) else dict(entry or {})
        check_fields(spec, METHOD_FIELDS, where)
        if "config" not in spec:
            raise ConfigError(f"{where}.config: missing; give an `arp fit` config")
        for task in spec.get("paper") or {}:
            _check_name(task, [t.name for t in tasks], f"{where}.paper.{task}", "task")
        specs[name] = spec
    for task in tasks:
        for name in task.methods:
            _check_name(name, specs, f"tasks.{task.name}.methods.{name}", "method")
    return {task.name: [_method(name, spec, task, fit_overrides or {})
                        for name, spec in specs.items()] for task in tasks}


def select_methods(methods: dict[str, list[Method]], names: list[str] | None
                   ) -> dict[str, list[Method]]:
    """Only the methods ``names`` (``only_methods``; None: all), in the file's order. Their
    jobs and records are those of the whole file's, so a later run of all of it redoes none."""
    if names is None:
        return methods
    known = list(dict.fromkeys(m.name for task_methods in methods.values() for m in task_methods))
    for i, name in enumerate(names):
        _check_name(name, known, f"only_methods[{i}]", "method")
    return {task: [m for m in task_methods if m.name in names]
            for task, task_methods in methods.items()}


def select_tasks(tasks: list[Task], names: list[str] | None) -> list[Task]:
    """Only the tasks ``names`` (``only_tasks``; None: all), in the file's order, with the
    whole file's jobs and records (a task run alone makes its dataset and agents as the
    whole file does, so a later run of all of it redoes none of them)."""
    if names is None:
        return tasks
    for i, name in enumerate(names):
        _check_name(name, [t.name for t in tasks], f"only_tasks[{i}]", "task")
    return [t for t in tasks if t.name in names]


def _method(name: str, spec: dict[str, Any], task: Task, fit_overrides: dict[str, Any]
            ) -> Method:
    overlays = task.methods.get(name, ())
    for path in overlays:
        _read_yaml(path, f"tasks.{task.name}.methods.{name}")
    where = f"methods.{name}.config"
    configs = (*task.fit, *_configs(spec["config"], where), *overlays)
    model, data = _init_args(configs, where)
    overrides = {**fit_overrides, **task.overrides, **(spec.get("overrides") or {})}
    model = {**model, **_section(overrides, "model.init_args.")}
    data = {**data, **_section(overrides, "data.init_args.")}
    label = spec.get("label") or data.get("label") or BASE_LABEL
    return Method(name, configs, label, model, data, overrides, dict(spec.get("paper") or {}))


def _check_name(name: str, known: Any, where: str, kind: str) -> None:
    if name not in known:
        raise ConfigError(f"{where}: '{name}' is not a {kind} of this experiment ({kind}s: "
                          f"{', '.join(known)}){did_you_mean(name, known)}")


def check_orderings(orderings: list[dict[str, Any]] | None, methods: list[str],
                    tasks: list[str]) -> None:
    """Every ordering names methods and tasks of the experiment."""
    for i, ordering in enumerate(orderings or []):
        where = f"orderings[{i}]"
        if not isinstance(ordering, dict) or not isinstance(ordering.get("order"), str):
            raise ConfigError(f"{where}.order: missing; give e.g. 'ARP-DT > InstructRL'")
        for name in parse_order(ordering["order"])[0]:
            _check_name(name, methods, f"{where}.order", "method")
        for task in ordering.get("tasks") or []:
            _check_name(task, tasks, f"{where}.tasks", "task")


def _section(overrides: dict[str, Any], prefix: str) -> dict[str, Any]:
    return {k[len(prefix):]: v for k, v in overrides.items()
            if k.startswith(prefix) and "." not in k[len(prefix):]}
