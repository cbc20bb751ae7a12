"""Stages as cached jobs: fingerprint markers, and a scheduler that runs jobs side by side.

A job's output is up to date when the marker beside it records the same key, a fingerprint
of the job's own settings and of the results of the jobs it depends on, and every output
the marker lists still exists. A finished job writes its marker at once (atomically), so a
killed pipeline resumes with the jobs that had not finished. Jobs run where the pipeline's
launcher puts them (:mod:`~arp_lightning.launchers`: this machine's
:class:`~arp_lightning.jobs.JobPool` workers, or a cluster's jobs), each with its output in
its own log.

A job may also keep its result in a **record** (``arp experiment``'s results ledger), keyed
by its :func:`lineage`, which reads no file: a recorded job is done even where its outputs,
and those of the jobs it depends on, are gone, and a job that only recorded jobs depend on
is not run at all.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arp_lightning.atomic import write_json_atomic, write_text_atomic
from arp_lightning.fingerprint import fingerprint
from arp_lightning.launchers import Local


def lineage(job: Job) -> str:
    """A fingerprint of the job's settings and of those of every job it depends on, all the
    way up: what determines its result, computed without reading any output (a new machine
    computes the same)."""
    return fingerprint([job.settings, [lineage(d) for d in job.deps]])


def up_to_date(marker: Path, key: str) -> dict[str, Any] | None:
    """The result ``marker`` records if its key is ``key`` and every output it lists exists."""
    if not marker.is_file():
        return None
    saved = json.loads(marker.read_text())
    outputs = [Path(p) for p in saved.get("outputs", [])]
    if saved.get("key") == key and all(p.exists() for p in outputs):
        return saved["result"]
    return None


def write_marker(marker: Path, key: str, result: dict[str, Any],
                 seconds: float | None = None) -> None:
    timing = {} if seconds is None else {"wall_s": round(seconds, 1)}
    write_json_atomic(marker, {"key": key, "outputs": result.get("outputs", []),
                               "result": result, **timing})


def marker_seconds(marker: Path, key: str) -> float | None:
    """How long the job that wrote ``marker`` with ``key`` ran (None: another key, or not
    said)."""
    try:
        saved = json.loads(marker.read_text())
    except (OSError, ValueError):
        return None
    return saved.get("wall_s") if saved.get("key") == key else None


STATES = {"recorded": "recorded in the ledger", "cached": "up to date",
          "unneeded": "not needed (what depends on it is recorded)"}


@dataclass(eq=False)
class Job:
    """One stage run: ``fn(*args(results of deps))`` in a worker, cached by its marker.

    ``settings`` (JSON-able) and the results of ``deps`` make the key; ``after`` only orders
    (a job that must not overlap another, e.g. two writers of one store). ``fresh``: a
    folder deleted before the job runs (an outdated attempt; with ``resume``, an unfinished
    attempt with the same key is kept for the job to go on from). ``summary`` turns the
    result into the text after "done in N s". ``record``: where the result is also kept,
    an object with ``load(lineage) -> result | None`` and ``save(lineage, result, seconds)``.
    """

    name: str
    marker: Path
    settings: Any
    fn: Callable[..., dict[str, Any]]
    args: Callable[[list[dict[str, Any]]], tuple] = lambda results: ()
    deps: Sequence[Job] = ()
    after: Sequence[Job] = ()
    log: Path | None = None
    fresh: Path | None = None
    resume: bool = False
    summary: Callable[[dict[str, Any]], str] | None = None
    record: Any = None

    def key(self, dep_results: list[dict[str, Any]]) -> str:
        return fingerprint([self.settings, dep_results])

    @property
    def log_file(self) -> Path:
        """Where the job's output goes: ``log``, or beside its marker."""
        return self.log or self.marker.with_suffix(".log")


@dataclass
class Pipeline:
    """Runs jobs phase by phase, as many at a time as its launcher takes, and remembers
    every result.

    ``prefix`` starts each line printed (``arp experiment``). ``launcher`` says where jobs
    run (:class:`~arp_lightning.launchers.Local`, the default, or
    :class:`~arp_lightning.launchers.Submitit`), started on the first job with ``jobs`` and
    ``torch_threads``; it decides how many jobs are in flight at once, each with the same
    torch threads (``torch_threads`` locally) whatever runs beside it, so that a job makes
    the same result however it was scheduled. The jobs ready together are submitted
    together (one job array on a cluster).
    """

    prefix: str
    jobs: int = 2
    torch_threads: int = 1
    launcher: Any = field(default_factory=Local)
    results: dict[Job, dict[str, Any]] = field(default_factory=dict)
    seconds: dict[Job, float] = field(default_factory=dict)
    unneeded: set[Job] = field(default_factory=set)
    _launcher: Any = None

    def cached(self, job: Job) -> dict[str, Any] | None:
        """The job's result: its record's for a job with a record, else its marker's if it
        and everything it depends on are up to date."""
        if job in self.results:
            return self.results[job]
        if job.record is not None:
            saved = job.record.load(lineage(job))
        else:
            deps = [self.cached(d) for d in job.deps]
            if any(d is None for d in deps):
                return None
            saved = up_to_date(job.marker, job.key(deps))
        if saved is not None:
            self.results[job] = saved
        return saved

    def recorded(self, job: Job) -> bool:
        return job.record is not None and self.cached(job) is not None

    def prune(self, jobs: Sequence[Job]) -> None:
        """Mark the jobs that no unfinished job needs: those only recorded jobs depend on
        (transitively); they are skipped however their outputs are."""
        users = {d for job in jobs for d in job.deps}
        needed: set[Job] = set()
        todo = [job for job in jobs if (job.record is not None or job not in users)
                and not self.recorded(job)]
        while todo:
            job = todo.pop()
            if job not in needed:
                needed.add(job)
                todo += job.deps
        self.unneeded = {job for job in jobs if job not in needed}

    def run(self, phase: Sequence[Job]) -> None:
        """Run the phase's jobs that are not up to date, each once its deps and ``after`` jobs
        have finished. After a failure no job starts, the running ones finish and keep their
        markers, and the failures are raised together."""
        todo = [job for job in phase if self._report_state(job) == "to run"]
        if not todo:
            return
        if self._launcher is None:
            self._launcher = self.launcher.start(self.jobs, self.torch_threads)
        running: dict[Future, tuple[Job, str]] = {}
        failures: list[str] = []
        try:
            while todo or running:
                if not failures:
                    self._start_ready(todo, running)
                if not running:
                    if todo and not failures:
                        names = ", ".join(job.name for job in todo)
                        raise RuntimeError(f"{self.prefix}: jobs wait on jobs outside their "
                                           f"phase: {names}")
                    break
                for future in wait(running, return_when=FIRST_COMPLETED).done:
                    job, key = running.pop(future)
                    self._finish(job, key, future, failures)
        except KeyboardInterrupt:
            raise SystemExit(f"{self.prefix}: interrupted; finished jobs are kept, run it "
                             "again to resume") from None
        if failures:
            raise RuntimeError(f"{self.prefix}: " + "; ".join(failures))

    def close(self) -> None:
        if self._launcher is not None:
            self._launcher.close()
            self._launcher = None

    def _report_state(self, job: Job) -> str:
        state = self.state(job)
        if state != "to run":
            print(f"{self.prefix}:   {job.name}: {STATES[state]}, skipped")
        return state

    def state(self, job: Job) -> str:
        """``recorded``, ``cached``, ``unneeded`` or ``to run``."""
        if self.recorded(job):
            return "recorded"
        if job in self.unneeded:
            return "unneeded"
        return "cached" if self.cached(job) is not None else "to run"

    def _start_ready(self, todo: list[Job], running: dict[Future, tuple[Job, str]]) -> None:
        ready = [job for job in todo if all(d in self.results for d in job.deps)
                 and all(d in self.results or d in self.unneeded for d in job.after)]
        starting = ready[: self._launcher.slots - len(running)]
        if not starting:
            return
        calls, keys = [], []
        for job in starting:
            todo.remove(job)
            dep_results = [self.results[d] for d in job.deps]
            keys.append(job.key(dep_results))
            if job.fresh is not None:
                fresh_attempt(job.fresh, keys[-1], job.resume)
            calls.append((job.log_file, job.fn, job.args(dep_results)))
        futures = self._launcher.submit_all(calls)
        running.update(zip(futures, zip(starting, keys, strict=True), strict=True))

    def _finish(self, job: Job, key: str, future: Future, failures: list[str]) -> None:
        """Record a job that ended: its marker and line, or its failure."""
        log = job.log_file
        try:
            result, seconds = future.result()
        except BaseException as exc:  # the worker's, e.g. SystemExit from a bad config
            first_line = (str(exc).strip().splitlines() or [""])[0]
            failures.append(f"{job.name} failed with {type(exc).__name__}: {first_line} "
                            f"(all of it in {log})")
            return
        write_marker(job.marker, key, result, seconds)
        self.seconds[job] = seconds
        if job.record is not None:
            job.record.save(lineage(job), result, seconds, self.upstream_seconds(job))
        self.results[job] = result
        print(f"{self.prefix}:   {done_line(job, result, seconds)} (log: {log})")

    def upstream_seconds(self, job: Job) -> dict[str, float]:
        """``{job name: seconds}`` of every job upstream of ``job`` whose run time is known:
        it ran here, or its up-to-date marker says it (what the job's result cost)."""
        out: dict[str, float] = {}
        stack, seen = list(job.deps), set()
        while stack:
            dep = stack.pop()
            if dep in seen:
                continue
            seen.add(dep)
            seconds = self.seconds.get(dep)
            if seconds is None and all(d in self.results for d in dep.deps):
                seconds = marker_seconds(dep.marker,
                                         dep.key([self.results[d] for d in dep.deps]))
            if seconds is not None:
                out[dep.name] = round(seconds, 1)
            stack.extend(dep.deps)
        return out


def fresh_attempt(folder: Path, key: str, resume: bool) -> None:
    """Start a job's attempt in ``folder``: delete what is there, unless ``resume`` and it is
    an unfinished attempt with the same ``key`` (``<folder>/.attempt``), which the job then
    goes on from."""
    attempt = folder / ".attempt"
    same = resume and attempt.is_file() and attempt.read_text() == key
    if folder.exists() and not same:
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomic(attempt, key)


def done_line(job: Job, result: dict[str, Any], seconds: float) -> str:
    """``<job> done in N s[: summary]``: what the terminal shows for a finished job."""
    summary = f": {job.summary(result)}" if job.summary is not None else ""
    return f"{job.name} done in {seconds:.0f} s{summary}"


def dry_run_lines(pipeline: Pipeline, phases: Iterable[tuple[str, Sequence[Job]]]) -> list[str]:
    """One line per job, phase by phase: recorded, cached (its marker says it is up to
    date), unneeded (only recorded jobs depend on it) or to run."""
    lines = []
    for title, jobs in phases:
        lines.append(f"{pipeline.prefix} {title}")
        for job in jobs:
            lines.append(f"  {pipeline.state(job):<8} {job.name}  ({job.marker.parent})")
    return lines
