"""The results ledger: every finished evaluation, cycle-consistency and reward-map job of an
experiment as a small JSON record inside the repository, so its results outlive the machine
(and the runs, stores and checkpoints) that made them, and the report is made from them alone.

Layout, under ``<ledger_dir>[/<scale>]/``::

    jobs/<task>/<method>/seed_<n>.json          an evaluation's scores
    jobs/<task>/<method>/seed_<n>.cycle.json    its cycle-consistency table
    jobs/<dataset>/<method>/seed_<n>.return_sensitivity.json
                                                the agent's return sensitivity (one per
                                                  agent, whichever tasks score it)
    jobs/<task>/reward_map/<label>.json         a reward map's figures (its plots in the
    jobs/<task>/reward_map/<label>/*.png          folder of the same name)
    report.md, results.csv, scores.png          the report

A record holds ``job`` (its name), ``fingerprint``, ``result``, ``commit`` (``git describe``
of the code that ran it), ``wall_s``, ``upstream_wall_s`` (the run time of each job upstream
of it that ran then or whose marker said it: its fit, labels, collections), ``machine`` and
``finished`` (UTC). The fingerprint is
the job's :func:`~arp_lightning.pipeline.lineage`: its settings and those of every job it
depends on (the config files' digests, the mini-CLIP weights' fingerprint, each stage's
version in :data:`~arp_lightning.experiments.steps.VERSIONS`), never a file a new machine
would not have. A record with another fingerprint is stale and its job is redone; each is
written under a temporary name and renamed into place.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arp_lightning.atomic import copy_atomic, write_json_atomic
from arp_lightning.errors import ConfigError, one_line
from arp_lightning.experiments.spec import Method, Task, slug


@functools.cache
def commit() -> str | None:
    """``git describe --always --dirty`` of the working tree (None outside a checkout)."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=12"],
                             capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip()


@functools.cache
def machine() -> str:
    """``<host>: <arch>, <n> CPUs[, <GPU>]``."""
    import torch

    text = f"{platform.node()}: {platform.machine()}, {os.cpu_count()} CPUs"
    return text + (f", {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else "")


@dataclass(frozen=True)
class Record:
    """One job's record (a :class:`~arp_lightning.pipeline.Job`'s ``record``)."""

    path: Path
    job: str

    @property
    def folder(self) -> Path:
        """Where the record's images are kept."""
        return self.path.with_suffix("")

    def load(self, fingerprint: str) -> dict[str, Any] | None:
        """The recorded result; None where there is no record or a stale one. A record that
        cannot be read is one line naming its file."""
        entry = self.entry(fingerprint)
        return None if entry is None else entry["result"]

    def entry(self, fingerprint: str) -> dict[str, Any] | None:
        """The whole record (its result, wall time, machine, ...), as :meth:`load`."""
        if not self.path.is_file():
            return None
        try:
            entry = json.loads(self.path.read_text())
            saved, _ = entry["fingerprint"], entry["result"]
        except (ValueError, KeyError, TypeError) as exc:
            reason = f"no {exc}" if isinstance(exc, KeyError) else one_line(exc)
            raise ConfigError(f"{self.path}: not a readable ledger record ({reason}); delete "
                              "it to redo its job") from None
        return entry if saved == fingerprint else None

    def save(self, fingerprint: str, result: dict[str, Any], seconds: float,
             upstream: dict[str, float] | None = None) -> None:
        """Record a finished job's result: everything but its ``outputs`` (files of this
        machine), with its ``images`` copied beside the record, and the run time of the jobs
        upstream of it (``upstream``: job name -> seconds)."""
        kept = {k: v for k, v in result.items() if k != "outputs"}
        if "images" in kept:
            for image in map(Path, kept["images"]):
                copy_atomic(image, self.folder / image.name)
            kept["images"] = [Path(p).name for p in kept["images"]]
        write_json_atomic(self.path, {
            "job": self.job, "fingerprint": fingerprint, "result": kept, "commit": commit(),
            "wall_s": round(seconds, 1), "upstream_wall_s": upstream or {},
            "machine": machine(),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})

    def images(self, result: dict[str, Any]) -> list[Path]:
        """The recorded result's images, where the ledger keeps them."""
        return [self.folder / name for name in result.get("images", [])]


@dataclass(frozen=True)
class Ledger:
    """An experiment's ledger folder at one scale, and where each job's record goes."""

    folder: Path

    def _jobs(self, task: Task) -> Path:
        return self.folder / "jobs" / task.slug

    def evaluation(self, task: Task, method: Method, seed: int, job: str) -> Record:
        return Record(self._jobs(task) / method.slug / f"seed_{seed}.json", job)

    def cycle(self, task: Task, method: Method, seed: int, job: str) -> Record:
        return Record(self._jobs(task) / method.slug / f"seed_{seed}.cycle.json", job)

    def return_sensitivity(self, dataset: str, method: Method, seed: int, job: str) -> Record:
        return Record(self.folder / "jobs" / dataset / method.slug /
                      f"seed_{seed}.return_sensitivity.json", job)

    def reward_map(self, task: Task, label: str, job: str) -> Record:
        return Record(self._jobs(task) / "reward_map" / f"{slug(label)}.json", job)
