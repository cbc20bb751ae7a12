"""Stages as cached jobs: fingerprint markers, and a scheduler that runs jobs side by side.

A job's output is up to date when the marker beside it records the same key, a fingerprint
of the job's own settings and of the results of the jobs it depends on, and every output
the marker lists still exists. A finished job writes its marker at once (atomically), so a
killed pipeline resumes with the jobs that had not finished. Jobs run in
:class:`~arp_lightning.jobs.JobPool` workers, each with its output in its own log.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def fingerprint(*parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def file_digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def up_to_date(marker: Path, key: str) -> dict[str, Any] | None:
    """The result ``marker`` records if its key is ``key`` and every output it lists exists."""
    if not marker.is_file():
        return None
    saved = json.loads(marker.read_text())
    outputs = [Path(p) for p in saved.get("outputs", [])]
    if saved.get("key") == key and all(p.exists() for p in outputs):
        return saved["result"]
    return None


def write_marker(marker: Path, key: str, result: dict[str, Any]) -> None:
    marker.parent.mkdir(parents=True, exist_ok=True)
    partial = marker.with_name(marker.name + ".partial")
    partial.write_text(json.dumps({"key": key, "outputs": result.get("outputs", []),
                                   "result": result}, indent=2, default=str))
    partial.replace(marker)


@dataclass(eq=False)
class Job:
    """One stage run: ``fn(*args(results of deps))`` in a worker, cached by its marker.

    ``settings`` (JSON-able) and the results of ``deps`` make the key; ``after`` only orders
    (a job that must not overlap another, e.g. two writers of one store). ``fresh``: a
    folder deleted before the job runs (an unfinished or outdated attempt). ``summary``
    turns the result into the text after "done in N s".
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
    summary: Callable[[dict[str, Any]], str] | None = None

    def key(self, dep_results: list[dict[str, Any]]) -> str:
        return fingerprint(self.settings, dep_results)


@dataclass
class Pipeline:
    """Runs jobs phase by phase, ``jobs`` at a time, and remembers every result.

    ``prefix`` starts each line printed (``arp experiment``). A phase's job gets
    ``jobs * torch_threads // (jobs it runs beside)`` torch threads, so a job that runs
    alone (a labelling pass) uses every core.
    """

    prefix: str
    jobs: int = 2
    torch_threads: int = 1
    results: dict[Job, dict[str, Any]] = field(default_factory=dict)
    _pool: Any = None

    def cached(self, job: Job) -> dict[str, Any] | None:
        """The job's recorded result if it and everything it depends on are up to date."""
        if job in self.results:
            return self.results[job]
        deps = [self.cached(d) for d in job.deps]
        if any(d is None for d in deps):
            return None
        saved = up_to_date(job.marker, job.key(deps))
        if saved is not None:
            self.results[job] = saved
        return saved

    def run(self, phase: Sequence[Job]) -> None:
        """Run the phase's jobs that are not up to date, each once its deps and ``after`` jobs
        have finished. After a failure no job starts, the running ones finish and keep their
        markers, and the failures are raised together."""
        from arp_lightning.jobs import JobPool

        todo = [job for job in phase if self._report_cached(job) is None]
        if not todo:
            return
        if self._pool is None:
            self._pool = JobPool(self.jobs, self.torch_threads).__enter__()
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
        if self._pool is not None:
            self._pool.__exit__(None, None, None)
            self._pool = None

    def _report_cached(self, job: Job) -> dict[str, Any] | None:
        saved = self.cached(job)
        if saved is not None:
            print(f"{self.prefix}:   {job.name}: up to date, skipped")
        return saved

    def _start_ready(self, todo: list[Job], running: dict[Future, tuple[Job, str]]) -> None:
        ready = [job for job in todo if all(d in self.results for d in (*job.deps, *job.after))]
        for job in ready[: self.jobs - len(running)]:
            todo.remove(job)
            beside = min(self.jobs, len(running) + len(ready))
            threads = max(self.torch_threads, self.jobs * self.torch_threads // beside)
            dep_results = [self.results[d] for d in job.deps]
            if job.fresh is not None and job.fresh.exists():
                shutil.rmtree(job.fresh)
            log = job.log or job.marker.with_suffix(".log")
            future = self._pool.submit(log, job.fn, *job.args(dep_results), threads=threads)
            running[future] = (job, job.key(dep_results))

    def _finish(self, job: Job, key: str, future: Future, failures: list[str]) -> None:
        """Record a job that ended: its marker and line, or its failure."""
        log = job.log or job.marker.with_suffix(".log")
        try:
            result, seconds = future.result()
        except BaseException as exc:  # the worker's, e.g. SystemExit from a bad config
            first_line = (str(exc).strip().splitlines() or [""])[0]
            failures.append(f"{job.name} failed with {type(exc).__name__}: {first_line} "
                            f"(all of it in {log})")
            return
        write_marker(job.marker, key, result)
        self.results[job] = result
        print(f"{self.prefix}:   {done_line(job, result, seconds)} (log: {log})")


def done_line(job: Job, result: dict[str, Any], seconds: float) -> str:
    """``<job> done in N s[: summary]``: what the terminal shows for a finished job."""
    summary = f": {job.summary(result)}" if job.summary is not None else ""
    return f"{job.name} done in {seconds:.0f} s{summary}"


def dry_run_lines(pipeline: Pipeline, phases: Iterable[tuple[str, Sequence[Job]]]) -> list[str]:
    """One line per job, phase by phase: whether its marker says it is up to date."""
    lines = []
    for title, jobs in phases:
        lines.append(f"{pipeline.prefix} {title}")
        for job in jobs:
            state = "cached" if pipeline.cached(job) is not None else "to run"
            lines.append(f"  {state:<7} {job.name}  ({job.marker.parent})")
    return lines
