"""Where an experiment's jobs run (``launcher``, arp_lightning/launchers.py): a tiny
experiment through the CLI with the local launcher and with the submitit launcher
(submitit's local executor) gives the same ledger records and report, the submitit run
resuming without redoing a recorded job; bad launcher settings are one line naming the
field."""

import json
import re
import shutil
import sys
from pathlib import Path

import pytest

from arp_lightning.cli import main
from tests.test_experiment import tiny_experiment, write_experiment

# submitit's local executor: a process per job, as a SLURM job would be, one array a phase.
SUBMITIT = {"name": "submitit", "cluster": "local", "timeout_min": 20, "gpus_per_node": 0,
            "cpus_per_task": 1, "array_parallelism": 2}


def records(ledger: Path) -> dict[str, dict]:
    """Every ledger record's job, fingerprint and result, by its path in the ledger."""
    return {str(p.relative_to(ledger)): {k: v for k, v in json.loads(p.read_text()).items()
                                         if k in ("job", "fingerprint", "result")}
            for p in sorted((ledger / "jobs").rglob("*.json"))}


@pytest.mark.slow
def test_the_submitit_launcher_gives_the_local_ones_ledger_and_report_and_resumes(tmp_path,
                                                                                 capsys):
    """One experiment file (Maze I, InstructRL, seeds 0-2) run here (``jobs: 1``: one torch
    thread a job), then, into another ledger, with the submitit launcher given on the
    command line, as the resumption of a run killed after seed 0's evaluation was recorded
    there and seed 2's fit had started: seed 1's evaluation and seed 2's fit go as one
    array, then seed 2's evaluation; the records and the report are the local run's."""
    experiment = tiny_experiment(tmp_path)
    experiment.update(tasks={"Maze I": experiment["tasks"]["Maze I"]}, orderings=[],
                      methods={"InstructRL": experiment["methods"]["InstructRL"]},
                      seeds=[0, 1, 2], cycle=None, reward_map_levels=0, jobs=1)
    config = write_experiment(tmp_path / "tiny.yaml", experiment)
    main(["experiment", "--config", str(config)])
    assert "arp experiment [4/4] results" in capsys.readouterr().out
    here, there = tmp_path / "ledger/tiny", tmp_path / "cluster/tiny"
    seed_0 = there / "jobs/maze_i/instructrl/seed_0.json"
    seed_0.parent.mkdir(parents=True)
    shutil.copyfile(here / "jobs/maze_i/instructrl/seed_0.json", seed_0)
    shutil.rmtree(tmp_path / "runs/tiny/maze_i/instructrl/seed_2")

    main(["experiment", "--config", str(config), "--launcher", json.dumps(SUBMITIT),
          "--ledger_dir", str(tmp_path / "cluster")])
    out = capsys.readouterr().out
    assert "evaluate InstructRL seed 0 on Maze I: recorded in the ledger, skipped" in out
    assert "fit InstructRL seed 0 on maze_i: not needed" in out and "2 at a time)" in out
    done = re.findall(r"^arp experiment:   (.+) done in ", out, re.MULTILINE)
    assert sorted(done[:2]) == ["evaluate InstructRL seed 1 on Maze I",
                                "fit InstructRL seed 2 on maze_i"]
    assert done[2:] == ["evaluate InstructRL seed 2 on Maze I"]
    assert len(records(there)) == 3 and records(there) == records(here)
    assert (there / "results.csv").read_text() == (here / "results.csv").read_text()
    cost = "## Cost"  # each job's wall time, as it ran: the only part that differs
    report_here, report_there = ((folder / "report.md").read_text() for folder in (here, there))
    assert cost in report_here and report_there.split(cost)[0] == report_here.split(cost)[0]
    assert (tmp_path / "runs/tiny/maze_i/instructrl/seed_2/fit.log").is_file()  # its own log
    assert len(list((tmp_path / "runs/tiny/submitit").glob("*_log.out"))) == 3  # submitit's


def test_a_launcher_in_the_file_or_on_the_command_line_sets_the_jobs_in_flight(capsys):
    main(["quickstart", "--dry_run", "true", "--launcher",
          json.dumps({"name": "submitit", "partition": "gpu", "array_parallelism": 32})])
    assert "; 32 at a time)" in capsys.readouterr().out
    main(["quickstart", "--dry_run", "true", "--launcher", "submitit", "--jobs", "3"])
    assert "; 3 at a time)" in capsys.readouterr().out


FIELDS = "cluster, partition, timeout_min, gpus_per_node, cpus_per_task, mem_gb, "


@pytest.mark.parametrize("launcher, message", [
    ("slurm", r"launcher: unknown launcher 'slurm'; expected local or submitit$"),
    ("submitt", r"launcher: unknown launcher 'submitt'; expected local or submitit; did you "
                r"mean 'submitit'\?$"),
    ({"cluster": "local"}, r"launcher.name: missing; expected local or submitit$"),
    ({"name": "local", "jobs": 4}, r"launcher.jobs: the local launcher takes no fields"),
    ({"name": "submitit", "partiton": "gpu"},
     rf"launcher: unknown field 'partiton'; expected one of {FIELDS}array_parallelism, "
     r"folder; did you mean 'partition'\?$"),
    ({"name": "submitit", "cluster": "pbs"}, r"launcher.cluster: expected slurm or local, "
                                             r"got 'pbs'$"),
    ({"name": "submitit", "timeout_min": 0}, r"launcher.timeout_min: expected an integer of "
                                             r"at least 1, got 0$"),
    ({"name": "submitit", "mem_gb": "lots"}, r"launcher.mem_gb: expected null or a number "
                                             r"above 0, got 'lots'$"),
])
def test_bad_launcher_settings_are_one_line(tmp_path, launcher, message):
    with pytest.raises(SystemExit, match=rf"^arp quickstart: error: {message}") as err:
        main(["quickstart", "--dry_run", "true", "--out_dir", str(tmp_path / "runs"),
              "--launcher", launcher if isinstance(launcher, str) else json.dumps(launcher)])
    assert "\n" not in str(err.value) and not (tmp_path / "runs").exists()


def test_the_submitit_launcher_without_submitit_installed_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "submitit", None)  # its import fails
    with pytest.raises(SystemExit, match=r"^arp quickstart: error: launcher: the submitit "
                                         r"launcher needs the submitit package \(pip install "
                                         r"submitit\)$"):
        main(["quickstart", "--dry_run", "true", "--launcher", "submitit"])
