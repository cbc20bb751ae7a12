"""What an experiment file declares, resolved and checked: its tasks, the methods of each task
and the labels they train on, for the whole file and for the share of it one run makes
(``only_tasks``, ``only_methods``: the same jobs and records as the whole file's)."""

from __future__ import annotations

from dataclasses import dataclass

from arp_lightning.experiments.config import ExperimentConfig
from arp_lightning.experiments.labels import label_caches, parse_labels
from arp_lightning.experiments.spec import (
    Label,
    Method,
    Task,
    check_orderings,
    parse_methods,
    parse_tasks,
    select_methods,
    select_tasks,
)


@dataclass(frozen=True)
class Experiment:
    """Tasks, their methods (``methods[task name]``, in the file's order), the labels the
    methods train on (the base label first) and the feature caches the base label writes on
    each dataset (``caches[dataset name]``), which the whole file's methods read."""

    tasks: list[Task]
    methods: dict[str, list[Method]]
    labels: list[Label]
    caches: dict[str, dict]

    @property
    def every_method(self) -> list[Method]:
        """Each task's methods, task by task."""
        return [m for task in self.tasks for m in self.methods[task.name]]


def declared(config: ExperimentConfig) -> Experiment:
    """The whole file's experiment; every mistake is one line naming the field."""
    tasks = parse_tasks(config.tasks, config.store_folder, config.episodes)
    methods = parse_methods(config.methods, tasks, config.fit_overrides)
    every_method = [m for task in tasks for m in methods[task.name]]
    check_orderings(config.orderings, [m.name for m in every_method], [t.name for t in tasks])
    caches = {t.dataset.name: label_caches([m for u in tasks if u.dataset == t.dataset
                                            for m in methods[u.name]]) for t in tasks}
    return Experiment(tasks, methods, parse_labels(config.labels, every_method, tasks), caches)


def selected(whole: Experiment, config: ExperimentConfig) -> Experiment:
    """The share of ``whole`` this run makes: its ``only_tasks`` and ``only_methods`` (None:
    all) and the labels those methods train on, each label made as the whole file makes it
    (with the caches of all its methods)."""
    tasks = select_tasks(whole.tasks, config.only_tasks)
    methods = select_methods({t.name: whole.methods[t.name] for t in tasks}, config.only_methods)
    every_method = [m for task in tasks for m in methods[task.name]]
    return Experiment(tasks, methods, parse_labels(config.labels, every_method, tasks),
                      whole.caches)
