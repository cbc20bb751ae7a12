"""The worker pool the quickstart runs its fit and evaluate jobs in, and the pipeline's
results records (``arp experiment``'s ledger)."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from arp_lightning.experiments.ledger import Record
from arp_lightning.jobs import JobPool
from arp_lightning.pipeline import Job, Pipeline
from arp_lightning.store import TrajectoryStore, write_step_group
from tests.store_fixtures import write_store


def say_and_return(text: str) -> tuple[str, int]:
    import torch

    print(text)
    os.write(2, b"from C-level stderr\n")
    return text.upper(), torch.get_num_threads()


_KEPT_ALIVE = []  # like a trainer and its datamodule in a reference cycle not yet collected


def read_frames(path: str) -> int:
    store = TrajectoryStore(path)
    _KEPT_ALIVE.append(store)
    return int(store.read("frames", 0).sum())


def fail(message: str) -> None:
    print("about to fail")
    raise ValueError(message)


@pytest.mark.slow
def test_jobs_run_in_other_processes_with_their_output_in_their_logs(tmp_path, capfd):
    with JobPool(2, torch_threads=1) as pool:
        futures = [pool.submit(tmp_path / f"job{i}" / "out.log", say_and_return, f"job {i}")
                   for i in range(3)]
        results, seconds = zip(*(f.result() for f in futures), strict=True)
    assert results == (("JOB 0", 1), ("JOB 1", 1), ("JOB 2", 1))
    assert all(0 < s < 60 for s in seconds)
    for i in range(3):
        assert (tmp_path / f"job{i}/out.log").read_text() == f"job {i}\nfrom C-level stderr\n"
    assert "job 0" not in capfd.readouterr().out  # nothing reached this terminal


@pytest.mark.slow
def test_a_failing_job_raises_its_error_and_keeps_its_log(tmp_path):
    with JobPool(1) as pool:
        future = pool.submit(tmp_path / "fail.log", fail, "broken input")
        with pytest.raises(ValueError, match="broken input"):
            future.result()
    log = (tmp_path / "fail.log").read_text()
    assert log.startswith("about to fail") and "Traceback" in log and "broken input" in log


def write_pid_and_wait(path: str) -> None:
    partial = Path(path + ".partial")
    partial.write_text(str(os.getpid()))
    partial.rename(path)  # whole or absent, never half written
    time.sleep(1200)


RUNNER = """
import sys
from arp_lightning.jobs import JobPool
from tests.test_jobs import write_pid_and_wait
pool = JobPool(1)
pool.submit(sys.argv[1] + ".log", write_pid_and_wait, sys.argv[1]).result()
"""


@pytest.mark.slow
def test_a_killed_runners_workers_end_with_it_and_leave_nothing_running(tmp_path):
    """A runner stopped by a kill must not leave its workers on with their jobs (and the
    stores' locks they hold): they end once their parent is gone."""
    pid_file = tmp_path / "worker.pid"
    runner = subprocess.Popen([sys.executable, "-c", RUNNER, str(pid_file)],
                              cwd=Path(__file__).parent.parent)
    try:
        # the spawned worker imports torch first, which takes as long as the machine's load
        # makes it: wait for it or for the runner's end, with a guard far beyond either
        deadline = time.monotonic() + 900
        while not pid_file.exists() and runner.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert pid_file.exists(), f"the runner ended ({runner.poll()}) before its worker started"
        worker = int(pid_file.read_text())
        os.kill(worker, 0)  # running its job
    finally:
        runner.kill()
        runner.wait()
    deadline = time.monotonic() + 900  # the worker notices within its 0.5 s poll
    while running(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not running(worker)


def running(pid: int) -> bool:
    """Whether ``pid`` still runs (an ended one its new parent has not reaped yet does not)."""
    try:
        os.kill(pid, 0)
        status = Path(f"/proc/{pid}/status").read_text()
    except (ProcessLookupError, FileNotFoundError):
        return False
    return "\tZ" not in status.split("State:")[1][:4]


def test_jobs_must_be_positive():
    with pytest.raises(ValueError, match="jobs must be at least 1, got 0"):
        JobPool(0)


@pytest.mark.slow
def test_a_job_leaves_no_store_open_in_its_reused_worker(tmp_path):
    """A fine-tune reading a store, then a label writing it from another process: the
    quickstart's relabel failed on HDF5's file lock while the reused worker held the store."""
    path = tmp_path / "train.h5"
    write_store(path)
    with JobPool(1) as pool:
        pool.submit(tmp_path / "read.log", read_frames, str(path)).result()
        write_step_group(path, "labels", "late", {"rewards": np.zeros(15, np.float32)}, {})
    assert TrajectoryStore(path).label_attrs("late") == {}


def write_text(path: str, text: str) -> dict:
    Path(path).write_text(text)
    return {"outputs": [path], "text": text}


def write_threads(path: str) -> dict:
    import torch

    return write_text(path, str(torch.get_num_threads()))


@pytest.mark.slow
def test_a_job_running_alone_keeps_the_pools_torch_threads(tmp_path):
    """Two slots of one thread, one job: it gets one thread, not the idle slot's too (the
    count changes a CPU fit's sums, and so the agent)."""
    job = Job("alone", tmp_path / "alone.json", [], write_threads,
              lambda _: (str(tmp_path / "threads.txt"),))
    with JobPool(2, torch_threads=1) as pool:
        Pipeline("arp test", jobs=2, torch_threads=1, _launcher=pool).run([job])
    assert (tmp_path / "threads.txt").read_text() == "1"


@pytest.mark.slow
def test_a_recorded_job_is_done_without_any_output_and_a_stale_record_is_redone(tmp_path,
                                                                                capsys):
    """``made`` feeds ``scored``, whose result the ledger keeps: with every output and
    marker deleted, nothing runs; with another setting of ``made`` (a stale fingerprint),
    both run again, and the record is replaced."""
    def plan(text: str) -> list[Job]:
        made = Job("made", tmp_path / "made.json", [text], write_text,
                   lambda _: (str(tmp_path / "made.txt"), text))
        scored = Job("scored", tmp_path / "scored.json", ["score"], write_text,
                     lambda results: (str(tmp_path / "scored.txt"), results[0]["text"] + "!"),
                     deps=[made], record=Record(tmp_path / "ledger/scored.json", "scored"))
        return [made, scored]

    def run(jobs: list[Job]) -> str:
        pipeline = Pipeline("arp test", jobs=1, _launcher=pool)
        pipeline.prune(jobs)
        pipeline.run(jobs)
        return capsys.readouterr().out

    record = tmp_path / "ledger/scored.json"
    with JobPool(1) as pool:
        run(plan("A"))
        first = json.loads(record.read_text())
        assert first["job"] == "scored" and first["result"] == {"text": "A!"}
        for path in tmp_path.glob("*.*"):  # a new machine: outputs and markers gone
            path.unlink()
        out = run(plan("A"))
        assert "scored: recorded in the ledger, skipped" in out
        assert "made: not needed (what depends on it is recorded), skipped" in out
        assert " done in " not in out and not (tmp_path / "made.txt").exists()
        out = run(plan("B"))
    assert "made done in" in out and "scored done in" in out
    second = json.loads(record.read_text())
    assert second["result"] == {"text": "B!"} and second["fingerprint"] != first["fingerprint"]
