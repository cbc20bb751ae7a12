"""``arp experiment``: the job scheduler, the experiment files, the report, the results
ledger, step budgets, and a tiny two-task, two-method experiment end to end through the CLI
(dry run, run, cached rerun, rerun from the ledger alone with runs and stores deleted)."""

import csv
import io
import json
import multiprocessing
import re
import shutil
from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import pytest
import torch
import yaml

from arp_lightning.cli import main
from arp_lightning.errors import ConfigError
from arp_lightning.experiments import steps
from arp_lightning.experiments.arguments import budget_arguments
from arp_lightning.experiments.orderings import check_ordering, gaps_within_spread, ordering_verdict
from arp_lightning.experiments.report import (
    RewardMap,
    SeedRun,
    experiment_report,
    orderings_section,
    outcome_tables,
    results_csv,
)
from arp_lightning.experiments.sensitivity_report import sensitivity_tables
from arp_lightning.pipeline import Job, Pipeline
from tests.test_jobs import fail, write_text

ROOT = Path(__file__).parent.parent
EXPERIMENTS = sorted((ROOT / "configs/experiments").glob("*.yaml"))
TINY_POLICY = {"name": "frozen_features", "encoder": {"name": "mini_clip", "checkpoint": None},
               "hidden_dim": 16, "out_dim": 16}


def _job(tmp_path, name, fn, args, deps=(), record=None):
    return Job(name, tmp_path / f"{name}.json", [name, args], fn, lambda _: args, deps=deps,
               log=tmp_path / f"{name}.log", record=record)


@pytest.mark.slow
def test_a_failed_job_stops_what_follows_and_a_rerun_resumes_with_the_unfinished(tmp_path,
                                                                                   capsys):
    a = _job(tmp_path, "a", write_text, (str(tmp_path / "a.txt"), "A"))
    broken = _job(tmp_path, "broken", fail, ("bad input",))
    b = _job(tmp_path, "b", write_text, (str(tmp_path / "b.txt"), "B"), deps=[a])
    pipeline = Pipeline("arp test", jobs=1)  # one at a time: a, then broken, then (not) b
    with pytest.raises(RuntimeError, match=r"^arp test: broken failed with ValueError: bad "
                                           r"input \(all of it in .*broken.log\)$"):
        pipeline.run([a, broken, b])
    pipeline.close()
    assert (tmp_path / "a.json").is_file()  # finished before the failure: kept
    assert not (tmp_path / "b.json").exists()  # nothing starts after a failure
    capsys.readouterr()

    fixed = _job(tmp_path, "broken", write_text, (str(tmp_path / "c.txt"), "C"))
    again = Pipeline("arp test", jobs=2)
    again.run([a, fixed, b])
    again.close()
    out = capsys.readouterr().out
    assert "a: up to date, skipped" in out
    assert "broken done in" in out and "b done in" in out
    assert again.results[b]["text"] == "B"

    changed = _job(tmp_path, "a", write_text, (str(tmp_path / "a.txt"), "A2"))
    b_after = _job(tmp_path, "b", write_text, (str(tmp_path / "b.txt"), "B"), deps=[changed])
    third = Pipeline("arp test")
    assert third.cached(b_after) is None  # an upstream change reruns what depends on it
    assert third.cached(fixed) is not None


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.stem)
def test_every_experiment_file_plans_at_every_scale(path, capsys):
    for scale in ("cpu", "learn", "paper"):
        main(["experiment", "--config", str(path), "--config",
              str(ROOT / f"configs/experiments/scales/{scale}.yaml"), "--dry_run", "true",
              "--out_dir", "/nonexistent/runs", "--data_dir", "/nonexistent/data",
              "--ledger_dir", "/nonexistent/ledger"])
        out = capsys.readouterr().out
        assert f"/nonexistent/ledger/{scale}/report.md" in out
        assert " 0 cached" in out and "fit " in out and "evaluate " in out


def test_only_methods_plans_those_methods_with_the_whole_files_jobs(capsys):
    paper_main = ROOT / "configs/experiments/paper_main.yaml"
    learn = ROOT / "configs/experiments/scales/learn.yaml"
    plans = {}
    for only in (None, ["InstructRL", "ARP-DT", "ARP-DT+"]):
        main(["experiment", "--config", str(paper_main), "--config", str(learn),
              "--dry_run", "true", "--out_dir", "/nonexistent/runs", "--data_dir",
              "/nonexistent/data", "--ledger_dir", "/nonexistent/ledger",
              *(["--only_methods", json.dumps(only)] if only else [])])
        plans[bool(only)] = {line for line in capsys.readouterr().out.splitlines()
                             if line.startswith("  to run")}  # one line per job
    core, whole = plans[True], plans[False]
    assert core < whole and any("fit ARP-DT+ seed 2 on coinrun " in line for line in core)
    assert not any(name in line for line in core for name in ("fit BC", "GC-DT", "goal_image"))


def test_a_selections_jobs_have_the_whole_files_keys(monkeypatch, capsys):
    """BC alone on CoinRun reads the base label's patch tokens without the augmented copies
    the file's other methods need: its base label is still made with both, so that a share
    of the file run on its own leaves every record the whole file's report reads."""
    from arp_lightning import pipeline

    keys: dict[bool, dict[str, str]] = {}

    def capture(pipe, phases):
        keys[selection] = {job.name: pipeline.lineage(job) for _, phase in phases
                           for job in phase}
        return []

    monkeypatch.setattr(pipeline, "dry_run_lines", capture)
    for selection in (False, True):
        main(["experiment", "--config", str(ROOT / "configs/experiments/paper_main.yaml"),
              "--config", str(ROOT / "configs/experiments/scales/learn.yaml"),
              "--dry_run", "true", "--out_dir", "/nonexistent/runs", "--data_dir",
              "/nonexistent/data", "--ledger_dir", "/nonexistent/ledger",
              *(["--only_methods", '["BC"]', "--only_tasks", '["CoinRun"]'] if selection
                else [])])
    capsys.readouterr()
    share, whole = keys[True], keys[False]
    assert "label coinrun arp" in share and "fit BC seed 0 on coinrun" in share
    assert {name: whole[name] for name in share} == share


def test_only_tasks_plans_those_tasks_with_the_whole_files_jobs(capsys):
    paper_main = ROOT / "configs/experiments/paper_main.yaml"
    learn = ROOT / "configs/experiments/scales/learn.yaml"
    plans = {}
    for only in (None, ["Maze III"]):
        main(["experiment", "--config", str(paper_main), "--config", str(learn),
              "--dry_run", "true", "--out_dir", "/nonexistent/runs", "--data_dir",
              "/nonexistent/data", "--ledger_dir", "/nonexistent/ledger",
              "--only_methods", '["ARP-DT"]',
              *(["--only_tasks", json.dumps(only)] if only else [])])
        plans[bool(only)] = {line for line in capsys.readouterr().out.splitlines()
                             if line.startswith("  to run")}
    maze_iii, whole = plans[True], plans[False]
    assert maze_iii < whole  # the same jobs as in the whole file's plan
    # Maze III scores the Maze II agents: their data, labels and fits, and nothing of the rest
    assert any("fit ARP-DT seed 2 on maze_ii " in line for line in maze_iii)
    assert any("collect" in line and "maze_ii" in line for line in maze_iii)
    assert not any(other in line for line in maze_iii
                   for other in ("coinrun", "maze_i ", "maze_i/", "Maze I "))
    # its training env is Maze II's: Maze II's evaluation plays it, Maze III's the test env
    assert any("evaluate ARP-DT seed 2 on Maze II " in line for line in maze_iii)
    assert any("evaluate ARP-DT seed 2 on Maze III (test) " in line for line in maze_iii)


def test_tasks_on_one_dataset_share_their_agents_and_must_agree(tmp_path, capsys):
    bluegem = {"data": str(ROOT / "configs/tasks/coinrun/data.yaml"),
               "fit": str(ROOT / "configs/tasks/coinrun/fit.yaml"), "return_weight": 0.01,
               "finetune": str(ROOT / "configs/tasks/coinrun/finetune.yaml")}
    tasks = {"CoinRun": bluegem,
             "CoinRun-bluegem": {**bluegem, "envs": {"train": "arp/CoinRun-train-v0",
                                                     "test": "arp/CoinRunBluegem-test-v0"}}}
    common = ["--out_dir", str(tmp_path), "--data_dir", str(tmp_path), "--dry_run", "true",
              "--seeds", "[0]", "--methods", f"{{ARP-DT: {ROOT / 'configs/methods/arp_dt.yaml'}}}"]
    main(["experiment", "--tasks", json.dumps(tasks), *common])
    out = capsys.readouterr().out
    assert out.count("fit ARP-DT seed 0 on coinrun ") == 1
    assert "evaluate ARP-DT seed 0 on CoinRun-bluegem" in out
    tasks["CoinRun-bluegem"]["return_weight"] = 0.001
    with pytest.raises(SystemExit, match=r"tasks.CoinRun-bluegem: 'fit ARP-DT seed 0 on coinrun' "
                                         r"is made by two tasks with different settings"):
        main(["experiment", "--tasks", json.dumps(tasks), *common])



def coinrun_and_bluegem(tmp_path, monkeypatch, method: str, config: str,
                        reward_map_levels: int) -> tuple[list[str], list]:
    """``arp experiment`` arguments for CoinRun and CoinRun-bluegem (CoinRun's training env)
    with one method and seed, and the list its plans are appended to as they are built."""
    from arp_lightning.experiments import runner

    coinrun = {"data": str(ROOT / "configs/tasks/coinrun/data.yaml"),
               "fit": str(ROOT / "configs/tasks/coinrun/fit.yaml")}
    tasks = {"CoinRun": coinrun,
             "CoinRun-bluegem": {**coinrun, "envs": {"train": "arp/CoinRun-train-v0",
                                                     "test": "arp/CoinRunBluegem-test-v0"}}}
    args = ["experiment", "--tasks", json.dumps(tasks), "--out_dir", str(tmp_path / "runs"),
            "--data_dir", str(tmp_path / "data"), "--ledger_dir", str(tmp_path / "ledger"),
            "--seeds", "[0]", "--reward_map_levels", str(reward_map_levels),
            "--methods", f"{{{method}: {ROOT / 'configs/methods' / config}.yaml}}"]
    plans, build = [], runner.build_plan
    monkeypatch.setattr(runner, "build_plan", lambda *a: plans.append(build(*a)) or plans[-1])
    return args, plans


def test_two_tasks_sharing_a_training_env_play_it_once_and_both_read_its_record(
        tmp_path, monkeypatch, capsys):
    """CoinRun-bluegem scores CoinRun's agents on CoinRun's training env: CoinRun's evaluation
    plays it, bluegem's only its own test env, and bluegem's row takes its train score from
    CoinRun's record."""
    from arp_lightning.pipeline import lineage

    args, plans = coinrun_and_bluegem(tmp_path, monkeypatch, "ARP-DT", "arp_dt", 0)
    main([*args, "--dry_run", "true"])
    planned = [line for line in capsys.readouterr().out.splitlines() if "  evaluate" in line]
    assert len(planned) == 2
    assert "to run   evaluate ARP-DT seed 0 on CoinRun " in planned[0]
    assert "to run   evaluate ARP-DT seed 0 on CoinRun-bluegem (test) " in planned[1]
    (plan,) = plans
    first, second = (run.evaluations for run in plan.runs)
    assert first["train"] is first["test"] is second["train"] is not second["test"]
    assert second["test"].settings[0]["envs"] == {"test": "arp/CoinRunBluegem-test-v0"}

    def record(job, scores):
        job.record.save(lineage(job), {"scores": {"seed": 0, **scores}}, 1.0)

    record(first["train"], {"train/expert_normalized_score": 0.9,
                            "test/expert_normalized_score": 0.6})
    main([*args, "--report_only", "true"])  # the records so far, nothing run
    assert " done in " not in capsys.readouterr().out.replace("arp experiment: done in", "")
    rows = (tmp_path / "ledger/results.csv").read_text().splitlines()[1:]
    assert [row.split(",")[:5] for row in rows] == [["CoinRun", "ARP-DT", "0", "0.9", "0.6"]]
    assert not (tmp_path / "runs").exists()
    record(second["test"], {"test/expert_normalized_score": 0.7})
    main(args)  # both evaluations are recorded: nothing runs, the report is written
    assert " done in " not in capsys.readouterr().out.replace("arp experiment: done in", "")
    rows = (tmp_path / "ledger/results.csv").read_text().splitlines()[1:]
    assert [row.split(",")[:5] for row in rows] == [["CoinRun", "ARP-DT", "0", "0.9", "0.6"],
                                                    ["CoinRun-bluegem", "ARP-DT", "0", "0.9",
                                                     "0.7"]]



def test_two_tasks_sharing_a_training_env_map_it_once_and_both_read_its_record(
        tmp_path, monkeypatch, capsys):
    """CoinRun-bluegem's reward map of CoinRun's training env is CoinRun's: its own job maps
    only its test env, and its report section takes the training env from CoinRun's record
    (and not CoinRun's test env)."""
    from arp_lightning.pipeline import lineage

    train, test, bluegem = ("arp/CoinRun-train-v0", "arp/CoinRun-test-v0",
                            "arp/CoinRunBluegem-test-v0")
    args, plans = coinrun_and_bluegem(tmp_path, monkeypatch, "InstructRL", "instructrl", 2)
    main([*args, "--dry_run", "true"])
    planned = [line for line in capsys.readouterr().out.splitlines() if "  reward map" in line]
    assert [line.split("  (")[0] for line in planned] == [
        "  to run   reward map CoinRun arp", "  to run   reward map CoinRun-bluegem arp (test)"]
    (plan,) = plans
    ((own, own_envs),) = plan.reward_maps["CoinRun"]["arp"]
    (shared, shared_envs), (mine, mine_envs) = plan.reward_maps["CoinRun-bluegem"]["arp"]
    assert shared is own and own_envs == [train, test]
    assert shared_envs == [train] and mine_envs == [bluegem]
    assert mine.settings[0]["envs"] == [bluegem]

    def record(job, spearman):
        figures = {env: {"spearman": value} for env, value in spearman.items()}
        job.record.save(lineage(job), {"figures": figures}, 1.0)

    record(own, {train: 0.5, test: 0.4})
    record(mine, {bluegem: 0.3})
    for run in plan.runs:  # the scores too, for a report to be written
        for job in run.evaluations.values():
            job.record.save(lineage(job), {"scores": {"seed": 0}}, 1.0)
    main([*args, "--report_only", "true"])
    capsys.readouterr()
    report = (tmp_path / "ledger/report.md").read_text()
    section = report[report.index("### CoinRun-bluegem", report.index("## Reward maps")):]
    rows = [line for line in section.splitlines() if line.startswith("| arp |")]
    assert rows == [f"| arp | {train} | 0.500 | n/a |", f"| arp | {bluegem} | 0.300 | n/a |"]


def test_a_tasks_scores_take_each_env_from_the_evaluation_that_played_it():
    from arp_lightning.experiments.runner import task_scores

    shared = {"seed": 0, "initial_return": 0.3, "train/success_rate": 0.9,
              "test/success_rate": 0.6, "test/outcome/x": 0.1,
              "return_sweep": {"train": {"success_span": 0.2}, "test": {"success_span": 0.1}}}
    own = {"seed": 0, "initial_return": 0.3, "test/success_rate": 0.7,
           "return_sweep": {"test": {"success_span": 0.05}}}
    assert task_scores({"train": shared, "test": own}) == {
        "seed": 0, "initial_return": 0.3, "train/success_rate": 0.9, "test/success_rate": 0.7,
        "return_sweep": {"train": {"success_span": 0.2}, "test": {"success_span": 0.05}}}
    assert task_scores({"train": shared, "test": shared}) == shared



def test_rekeying_an_evaluation_that_now_plays_fewer_envs_keeps_only_theirs():
    import importlib.util

    spec = importlib.util.spec_from_file_location("rekey_ledgers",
                                                  ROOT / "docs/results/rekey_ledgers.py")
    rekey_ledgers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rekey_ledgers)
    result = {"scores": {"seed": 1, "train/success_rate": 0.9, "test/success_rate": 0.7,
                         "test/outcome/x": 0.2, "return_sweep": {"train": 1, "test": 2}}}
    assert rekey_ledgers.played_only(result, ["test"]) == {"scores": {
        "seed": 1, "test/success_rate": 0.7, "test/outcome/x": 0.2, "return_sweep": {"test": 2}}}
    assert rekey_ledgers.played_only(result, None) == result
    assert rekey_ledgers.played_only({"table": {}}, ["test"]) == {"table": {}}



def test_the_cost_counts_each_job_once_and_says_which_records_lack_their_upstream():
    from arp_lightning.experiments.cost_report import cost_section

    fit = {"fit ARP-DT seed 0 on coinrun": 300.0, "label coinrun arp": 100.0}
    entries = [
        {"job": "evaluate ARP-DT seed 0 on CoinRun", "wall_s": 60.0, "upstream_wall_s": fit,
         "machine": "vm: x86_64, 2 CPUs"},
        {"job": "evaluate ARP-DT seed 0 on CoinRun-bluegem (test)", "wall_s": 30.0,
         "upstream_wall_s": fit, "machine": "vm: x86_64, 2 CPUs"},
        {"job": "reward map CoinRun arp", "wall_s": 20.0, "machine": "gpu: x86_64, 16 CPUs"},
    ]
    text = cost_section(entries)
    assert "machines: gpu: x86_64, 16 CPUs; vm: x86_64, 2 CPUs." in text
    assert ("1 of the 3 records were made before the ledger kept the time of the jobs "
            "upstream of them") in text
    assert text.splitlines()[-7:] == ["| stage | jobs | wall (s) |", "|---|---|---|",
                                      "| label | 1 | 100 |", "| fit | 1 | 300 |",
                                      "| evaluate | 2 | 90 |", "| reward map | 1 | 20 |",
                                      "| total | 5 | 510 |"]
    assert cost_section([]) == ""


MAZE_I = {"data": str(ROOT / "configs/tasks/maze_i/data.yaml"),
          "fit": str(ROOT / "configs/tasks/maze_i/fit.yaml")}
ARP_DT = str(ROOT / "configs/methods/arp_dt.yaml")


@pytest.mark.parametrize("settings, message", [
    ({"tasks": {"Maze I": {**MAZE_I, "finetun": "x"}}},
     r"tasks.Maze I: unknown field 'finetun'; expected one of data, dataset,"),
    ({"tasks": {"Maze I": {"finetune": "configs/tasks/maze_i/finetune.yaml"}}},
     r"tasks.Maze I.data: missing"),
    ({"tasks": {"Maze I": {"data": "configs/tasks/maze_i/nope.yaml"}}},
     r"tasks.Maze I.data: config file 'configs/tasks/maze_i/nope.yaml' not found"),
    ({"methods": {"ARP-DT": {"config": ARP_DT, "label": "nope"}}},
     r"methods.ARP-DT: trains on label 'nope', which `labels` does not define"),
    ({"methods": {"ARP-DT": "configs/tasks/maze_i/missing.yaml"}},
     r"methods.ARP-DT.config: config file 'configs/tasks/maze_i/missing.yaml' not found"),
    ({"methods": {"ARP-DT": "BROKEN"}},
     r"methods.ARP-DT.config: .*broken.yaml:3:1: invalid YAML: expected"),
    ({"methods": {"ARP-DT": {"config": ARP_DT, "paper": {"Maze 1": {"test": 1}}}}},
     r"methods.ARP-DT.paper.Maze 1: 'Maze 1' is not a task of this experiment \(tasks: Maze "
     r"I\); did you mean 'Maze I'\?"),
    ({"tasks": {"Maze I": {**MAZE_I, "methods": {"ARP-DX": ARP_DT}}},
      "methods": {"ARP-DT": ARP_DT}},
     r"tasks.Maze I.methods.ARP-DX: 'ARP-DX' is not a method of this experiment"),
    ({"tasks": {"Maze I": {**MAZE_I, "methods": {"ARP-DT": 3}}}, "methods": {"ARP-DT": ARP_DT}},
     r"tasks.Maze I.methods.ARP-DT: expected an `arp fit` config file or a list of them"),
    ({"tasks": {"Maze I": {**MAZE_I, "methods": {"ARP-DT": "BROKEN"}}},
      "methods": {"ARP-DT": ARP_DT}},
     r"tasks.Maze I.methods.ARP-DT: .*broken.yaml:3:1: invalid YAML: expected"),
    ({"orderings": [{"order": "ARP-DT > GC-DT"}]},
     r"orderings\[0\].order: 'GC-DT' is not a method of this experiment \(methods: ARP-DT,"),
    ({"orderings": [{"order": "ARP-DT > InstructRL", "tasks": ["Maze IV"]}]},
     r"orderings\[0\].tasks: 'Maze IV' is not a task of this experiment"),
    ({"tasks": {"Maze I": {**MAZE_I, "score_expert": "maze_bsf"}}},
     r"tasks.Maze I.score_expert: unknown expert 'maze_bsf'; registered experts: "),
    ({"max_steps": 0}, r"max_steps must be at least 1, got 0"),
    ({"jobs": 0}, r"jobs must be at least 1, got 0"),
    ({"reward_map_levels": -1}, r"reward_map_levels must be at least 0, got -1"),
    ({"seeds": []}, r"seeds: give at least one seed"),
    ({"only_methods": ["ARP-DX"]},
     r"only_methods\[0\]: 'ARP-DX' is not a method of this experiment \(methods: ARP-DT, "
     r"ARP-DT\+, InstructRL\); did you mean 'ARP-DT'\?"),
    ({"only_tasks": ["Maze 1"]},
     r"only_tasks\[0\]: 'Maze 1' is not a task of this experiment \(tasks: Maze I\); did you "
     r"mean 'Maze I'\?"),
])
def test_bad_experiment_settings_are_one_line(tmp_path, settings, message):
    """Each mistake on top of the quickstart's settings (configs/quickstart.yaml)."""
    (tmp_path / "broken.yaml").write_text("model:\n  init: [1\n")
    args = ["quickstart", "--dry_run", "true", "--out_dir", str(tmp_path / "runs")]
    for key, value in settings.items():
        args += [f"--{key}", json.dumps(value).replace("BROKEN", str(tmp_path / "broken.yaml"))]
    with pytest.raises(SystemExit, match=message) as err:
        main(args)
    assert "\n" not in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.yaml"]  # nothing written


def test_an_orderings_claim_with_a_colon_stays_its_text(tmp_path, monkeypatch):
    """A quoted claim such as "fine-tuning: none < IDM" is read as written, not as YAML."""
    from arp_lightning.experiments import runner

    claim = "fine-tuning: none < IDM < VIP < both (Table 5)"
    file = tmp_path / "claims.yaml"
    file.write_text(f'orderings:\n  - order: ARP-DT > InstructRL\n    claim: "{claim}"\n')
    seen = []
    monkeypatch.setattr(runner, "run_experiment", lambda config, command: seen.append(config))
    main(["quickstart", "--config", str(file), "--dry_run", "true"])
    assert seen[0].orderings == [{"order": "ARP-DT > InstructRL", "claim": claim}]


def test_an_experiment_names_its_tasks_and_lists_every_setting_in_its_help(capsys):
    from dataclasses import fields

    from arp_lightning.experiments.config import ExperimentConfig

    with pytest.raises(SystemExit, match=r"^arp experiment: error: tasks: give at least one "
                                         r"task, e.g. "):
        main(["experiment", "--dry_run", "true"])
    with pytest.raises(SystemExit):
        main(["experiment", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for setting in fields(ExperimentConfig):
        assert f"--{setting.name} " in text
    assert "--eval_episodes EVAL_EPISODES levels per env in the evaluation (the paper: 100)" in text


def test_the_oracle_ceiling_maps_no_state_reward_and_marks_its_methods(monkeypatch, capsys):
    from arp_lightning.experiments import runner

    plans, build = [], runner.build_plan
    monkeypatch.setattr(runner, "build_plan", lambda *a: plans.append(build(*a)) or plans[-1])
    main(["experiment", "--config", str(ROOT / "configs/experiments/oracle_ceiling.yaml"),
          "--config", str(ROOT / "configs/experiments/scales/learn.yaml"), "--dry_run", "true",
          "--out_dir", "/nonexistent/runs", "--data_dir", "/nonexistent/data",
          "--ledger_dir", "/nonexistent/ledger"])
    (plan,) = plans
    assert plan.diagnostic_labels == {"oracle", "oracle_unshifted"}
    assert plan.diagnostic_methods == ["ARP-DT (oracle)", "ARP-DT (oracle, R scale 0.1)",
                                       "ARP-DT (oracle, unshifted)"]
    assert {label for maps in plan.reward_maps.values() for label in maps} == {"arp"}
    out = capsys.readouterr().out
    assert "label maze_i oracle " in out and "fit ARP-DT (oracle) seed 0 on maze_i " in out
    assert all(run.task.envs["test"].endswith("-dev-v0") for run in plan.runs)
    # the planner normalizes the scores of the agents trained on the PPO agent's demos
    experts = {job.name: job.settings[0]["expert"] for job in plan.jobs
               if job.name.startswith("evaluate ARP-DT seed 0 on Maze I ")
               or job.name == "evaluate ARP-DT seed 0 on Maze I"}
    assert experts == {"evaluate ARP-DT seed 0 on Maze I": "maze_bfs",
                       "evaluate ARP-DT seed 0 on Maze I (Boltzmann demos)":
                           {"name": "boltzmann", "temperature": 0.7, "persistence": 0.9},
                       "evaluate ARP-DT seed 0 on Maze I (PPO demos)": "maze_bfs"}


def planned_jobs(monkeypatch, args: list[str]) -> dict[str, str]:
    """Every job of ``arp <args> --dry_run true``, by name: its key (lineage)."""
    from arp_lightning.experiments import runner
    from arp_lightning.pipeline import lineage

    plans, build = [], runner.build_plan
    monkeypatch.setattr(runner, "build_plan", lambda *a: plans.append(build(*a)) or plans[-1])
    main([*args, "--dry_run", "true"])
    (plan,) = plans
    return {job.name: lineage(job) for job in plan.jobs}


def test_a_moved_config_keeps_every_key_and_an_edited_one_redoes_its_jobs(tmp_path, monkeypatch,
                                                                          capsys):
    """Jobs' keys hold what the configs say (their digests), not where they are."""
    moved = tmp_path / "elsewhere"
    shutil.copytree(ROOT / "configs/tasks/maze_i", moved)
    for stem in ("arp_dt", "arp_dt_plus"):
        shutil.copy(ROOT / f"configs/methods/{stem}.yaml", moved)

    def keys(folder: Path, methods_folder: Path | None = None) -> dict[str, str]:
        tasks = {"Maze I": {"data": str(folder / "data.yaml"), "fit": str(folder / "fit.yaml"),
                            "finetune": str(folder / "finetune.yaml")}}
        methods = {name: str((methods_folder or folder) / f"{stem}.yaml") for name, stem in
                   (("ARP-DT", "arp_dt"), ("ARP-DT+", "arp_dt_plus"))}
        return planned_jobs(monkeypatch, [
            "quickstart", "--tasks", json.dumps(tasks), "--methods", json.dumps(methods),
            "--out_dir", "/nonexistent/runs", "--data_dir", "/nonexistent/data"])

    here = keys(ROOT / "configs/tasks/maze_i", ROOT / "configs/methods")
    assert keys(moved) == here
    with open(moved / "arp_dt.yaml", "a") as f:
        f.write("seed_everything: 1\n")
    edited = keys(moved)
    changed = {name for name in here if edited[name] != here[name]}
    assert changed == {f"{stage} ARP-DT seed {seed} on {where}" for seed in (0, 1)
                       for stage, where in (("fit", "maze_i"), ("evaluate", "Maze I"),
                                            ("return sensitivity", "maze_i"))}
    capsys.readouterr()


def canned_runs() -> dict:
    """Two tasks x two methods x two seeds of evaluation (and cycle) files."""
    scores = {  # task, method -> per seed (train score, test score, test goal misgen.)
        ("Maze I", "ARP-DT"): [(0.9, 0.4, 0.2), (0.8, 0.6, 0.4)],
        ("Maze I", "InstructRL"): [(0.9, 0.3, 0.5), (0.9, 0.3, 0.7)],
        ("CoinRun", "ARP-DT"): [(1.0, 0.5, None), (1.0, 0.5, None)],
        ("CoinRun", "InstructRL"): [(1.0, 0.7, None), (0.8, 0.5, None)],
    }
    runs: dict = {}
    for (task, method), seeds in scores.items():
        for seed, (train, test, misgen) in enumerate(seeds):
            evaluation = {
                "seed": seed, "episodes": 10, "train/success_rate": train,
                "train/expert_normalized_score": train, "test/success_rate": test,
                "test/expert_normalized_score": test, "test/goal_misgeneralization": misgen,
                "test/episode_length": 50.0}
            cycle = None
            if task == "CoinRun":
                cycle = {"succ_succ_across_levels": 20.0 + seed, "fail_fail_across_levels": None,
                         "succ_fail_within_level": 10.0 if method == "ARP-DT" else 30.0}
            runs.setdefault(task, {}).setdefault(method, []).append(
                SeedRun(seed, evaluation, cycle))
    return runs


def test_the_report_of_canned_evaluations_matches_the_hand_written_one(tmp_path):
    runs = canned_runs()
    paper = {"ARP-DT": {"CoinRun": {"train": "89.58 ± 2.08", "test": "63.32 ± 2.01",
                                    "succ_fail_within_level": "30.18 ± 1.21",
                                    "source": "Table 5"}}}
    orderings = [{"order": "ARP-DT > InstructRL", "claim": "ARP-DT beats InstructRL"},
                 {"order": "ARP-DT < InstructRL", "metric": "cycle/succ_fail_within_level",
                  "tasks": ["CoinRun"]}]
    experiment_report(tmp_path / "out", runs, paper, orderings, title="Canned")
    text = (tmp_path / "out/report.md").read_text()
    expected_test = "\n".join([
        "| method | Maze I test | Maze I goal misgen. | Maze I paper | CoinRun test | "
        "CoinRun goal misgen. | CoinRun paper |",
        "|---|---|---|---|---|---|---|",
        "| ARP-DT | 50.0 ± 10.0 | 30.0 ± 10.0 | – | 50.0 ± 0.0 | n/a | 63.32 ± 2.01 (Table 5) |",
        "| InstructRL | 30.0 ± 0.0 | 60.0 ± 10.0 | – | 60.0 ± 10.0 | n/a | – |",
    ])
    expected_train = "\n".join([
        "| method | Maze I train | Maze I paper | CoinRun train | CoinRun paper |",
        "|---|---|---|---|---|",
        "| ARP-DT | 85.0 ± 5.0 | – | 100.0 ± 0.0 | 89.58 ± 2.08 (Table 5) |",
        "| InstructRL | 90.0 ± 0.0 | – | 90.0 ± 10.0 | – |",
    ])
    expected_cycle = "\n".join([
        "| pair | ARP-DT | ARP-DT paper | InstructRL | InstructRL paper |",
        "|---|---|---|---|---|",
        "| (succ, succ) across levels ↑ | 20.5 ± 0.5 | – | 20.5 ± 0.5 | – |",
        "| (fail, fail) across levels ↑ | n/a | – | n/a | – |",
        "| (succ, fail) within a level ↓ | 10.0 ± 0.0 | 30.18 ± 1.21 (Table 5) | 30.0 ± 0.0 | – |",
    ])
    expected_orderings = "\n".join([
        "- **ARP-DT beats InstructRL** (test/expert_normalized_score):",
        "  - Maze I: ARP-DT 0.500 > InstructRL 0.300: **holds**",
        "  - CoinRun: ARP-DT 0.500 > InstructRL 0.600: **does not hold**",
        "    - test goal misgeneralization: ARP-DT n/a, InstructRL n/a",
        "- **ARP-DT < InstructRL** (cycle/succ_fail_within_level):",
        "  - CoinRun: ARP-DT 10.000 < InstructRL 30.000: **holds**",
    ])
    for block in (expected_test, expected_train, expected_cycle, expected_orderings):
        assert block in text
    assert "## Per task: every score (fractions)" in text and "| ARP-DT | 0, 1 |" in text
    csv = (tmp_path / "out/results.csv").read_text().splitlines()
    assert csv[0].startswith("task,method,seed,train/expert_normalized_score,")
    assert csv[1].startswith("Maze I,ARP-DT,0,0.9,0.4,")
    assert len(csv) == 1 + 8 and (tmp_path / "out/scores.png").is_file()
    assert "Diagnostic" not in text
    experiment_report(tmp_path / "marked", runs, diagnostic=["ARP-DT"])
    marked = (tmp_path / "marked/report.md").read_text()
    assert "**Diagnostic, not a method: ARP-DT.**" in marked
    assert marked.index("Diagnostic, not a method") < marked.index("| method |")


def test_results_csv_keeps_a_method_name_with_a_comma_in_one_field():
    scores = {"Maze I": {"ARP-DT (oracle, R scale 0.1)": [
        {"seed": 2, "train/expert_normalized_score": 0.5, "test/expert_normalized_score": 0.25}]}}
    (row,) = csv.DictReader(io.StringIO(results_csv(scores)))
    assert (row["task"], row["method"], row["seed"]) == ("Maze I", "ARP-DT (oracle, R scale 0.1)",
                                                         "2")
    assert row["test/expert_normalized_score"] == "0.25" and row["test/success_rate"] == ""
    assert None not in row  # no field spilled past the header


def test_the_outcome_table_shows_how_episodes_ended_where_the_env_says():
    ended = {"RSSM": [{"test/outcome/success": 0.1, "test/outcome/distractor_lifted": 0.3},
                      {"test/outcome/success": 0.3, "test/outcome/distractor_lifted": 0.1}],
             "ARP-RSSM+": [{"test/outcome/success": 0.5, "test/outcome/distractor_lifted": 0.0}]}
    scores = {"Pick Up Cup": ended, "Maze I": {"RSSM": [{"test/expert_normalized_score": 1.0}]}}
    text = outcome_tables(scores, ["Maze I", "Pick Up Cup"], ["RSSM", "ARP-RSSM+"])
    assert text == "\n".join([
        "## Pick Up Cup: how the episodes ended (%)",
        "",
        "| method | test success | test distractor lifted |",
        "|---|---|---|",
        "| RSSM | 20.0 ± 10.0 | 20.0 ± 10.0 |",
        "| ARP-RSSM+ | 50.0 | 0.0 |",  # one seed: no spread
    ])
    assert outcome_tables({"Maze I": scores["Maze I"]}, ["Maze I"], ["RSSM"]) == ""


def test_an_ordering_inside_the_seed_spread_is_called_a_tie():
    scores = {"Maze III": {
        "ARP-DT": [{"test/expert_normalized_score": v} for v in (0.25, 0.27, 0.28)],
        "InstructRL": [{"test/expert_normalized_score": v} for v in (0.22, 0.26, 0.29)],
        "BC": [{"test/expert_normalized_score": v} for v in (0.10, 0.10, 0.11)]}}
    ordering = {"order": "ARP-DT > InstructRL > BC"}
    assert check_ordering(scores, ordering, "Maze III")[0] == "holds"
    assert ordering_verdict(scores, ordering, "Maze III") == ("a tie at these seeds (the means "
                                                              "hold)")
    assert gaps_within_spread(scores, ordering, "Maze III") == [
        "ARP-DT 0.267 > InstructRL 0.257, gap 0.010 against std 0.029"]
    text = orderings_section(scores, [ordering], ["Maze III"], {}).splitlines()
    assert text[2:4] == [
        "  - Maze III: ARP-DT 0.267 > InstructRL 0.257 > BC 0.103: **a tie at these seeds "
        "(the means hold)**",
        "    - within one seed std: ARP-DT 0.267 > InstructRL 0.257, gap 0.010 against std "
        "0.029"]
    reversed_tie = {"order": "InstructRL > ARP-DT"}
    assert ordering_verdict(scores, reversed_tie, "Maze III") == ("a tie at these seeds (the "
                                                                  "means do not)")
    assert ordering_verdict(scores, {"order": "ARP-DT > BC"}, "Maze III") == "holds"
    # equal means are equal, whatever float32 made of the seeds' fractions
    tied = {"CoinRun": {"ARP-DT": [{"test/expert_normalized_score": np.float32(v)}
                                   for v in (0.68, 0.58, 0.66)],
                        "InstructRL": [{"test/expert_normalized_score": np.float32(v)}
                                       for v in (0.69, 0.59, 0.64)]}}
    assert check_ordering(tied, {"order": "ARP-DT > InstructRL"}, "CoinRun")[0] == "does not hold"
    assert check_ordering(tied, {"order": "ARP-DT >= InstructRL"}, "CoinRun")[0] == "holds"
    one_seed = {"Maze III": {m: runs[:1] for m, runs in scores["Maze III"].items()}}
    assert gaps_within_spread(one_seed, ordering, "Maze III") == []
    assert ordering_verdict(one_seed, ordering, "Maze III") == "holds"  # no spread: no tie


def test_an_ordering_that_fails_shows_the_return_sensitivity_and_goal_misgeneralization():
    def run(score, misgen, tv=None):
        out = {"test/expert_normalized_score": score, "test/goal_misgeneralization": misgen}
        if tv is not None:
            out.update({"return_sensitivity/permuted/tv": tv,
                        "return_sensitivity/frame/tv": 0.3})
        return out

    scores = {"Maze II": {"ARP-DT": [run(0.20, 0.30, 0.01), run(0.22, 0.32, 0.03)],
                          "InstructRL": [run(0.40, 0.10), run(0.42, 0.12)]}}
    maps = {"Maze II": {"arp": RewardMap({"arp/MazeII-test-v0": {"spearman": 0.25}}, [])}}
    ordering = {"order": "ARP-DT > InstructRL", "claim": "ARP beats text"}
    assert ordering_verdict(scores, ordering, "Maze II") == "does not hold"
    assert orderings_section(scores, [ordering], ["Maze II"], maps).splitlines()[1:] == [
        "- **ARP beats text** (test/expert_normalized_score):",
        "  - Maze II: ARP-DT 0.210 > InstructRL 0.410: **does not hold**",
        "    - return sensitivity (another window's R_t): ARP-DT tv 0.020 (frames 0.300)",
        "    - test goal misgeneralization: ARP-DT 0.310, InstructRL 0.110",
        "    - reward maps: arp on arp/MazeII-test-v0: Spearman 0.250",
    ]
    table = sensitivity_tables(scores, ["Maze II"], ["ARP-DT", "InstructRL"]).splitlines()
    assert table[-3:] == ["| method | distance | another window's R_t | R_t + 1 std | another "
                          "window's frames |", "|---|---|---|---|---|",
                          "| ARP-DT | tv | 0.020 ± 0.010 | n/a | 0.300 ± 0.000 |"]
    assert sensitivity_tables({"Maze II": {"InstructRL": scores["Maze II"]["InstructRL"]}},
                              ["Maze II"], ["InstructRL"]) == ""


def test_an_ordering_without_a_measurement_is_not_judged():
    runs = canned_runs()
    scores = {t: {m: [r.scores() for r in rs] for m, rs in by.items()} for t, by in runs.items()}
    verdict, numbers = check_ordering(scores, {"order": "ARP-DT >= GC-DT"}, "Maze I")
    assert verdict == "n/a (not measured)" and numbers == "ARP-DT 0.500 >= GC-DT n/a"


def _events(folder: Path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder))
    acc.Reload()
    return acc


def tiny_experiment(tmp_path: Path) -> dict:
    """A tiny two-task (Maze I; Maze III, trained on Maze II with its own InstructRL
    configs), two-method experiment, one seed, with cycle-consistency and reward maps, its
    folders and weights under ``tmp_path``."""
    from tests.tiny_clip import located_weights

    checkpoint = located_weights(tmp_path / "mini_clip.safetensors")
    overlay = tmp_path / "lr.yaml"
    overlay.write_text("model:\n  init_args:\n    optim:\n      lr: 0.0007\n")
    tiny = {"model.init_args.transformer.width": 16, "model.init_args.obs_encoder": TINY_POLICY,
            "data.init_args.features": "mini_clip"}
    experiment = {
        "title": "Tiny",
        "tasks": {
            "Maze I": {"data": str(ROOT / "configs/tasks/maze_i/data.yaml"),
                       "fit": str(ROOT / "configs/tasks/maze_i/fit.yaml"),
                       "finetune": str(ROOT / "configs/tasks/maze_i/finetune.yaml")},
            "Maze III": {"data": str(ROOT / "configs/tasks/maze_ii/data.yaml"),
                         "fit": str(ROOT / "configs/tasks/maze_ii/fit.yaml"),
                         "finetune": str(ROOT / "configs/tasks/maze_ii/finetune.yaml"),
                         "envs": {"train": "arp/MazeII-train-v0",
                                  "test": "arp/MazeIII-test-v0"},
                         "methods": {"InstructRL": str(overlay)}},
        },
        "methods": {
            "ARP-DT+": {"config": str(ROOT / "configs/methods/arp_dt_plus.yaml"),
                        "overrides": tiny},
            "InstructRL": {"config": str(ROOT / "configs/methods/instructrl.yaml"),
                           "overrides": tiny},
        },
        "orderings": [{"order": "ARP-DT+ >= InstructRL"}],
        "out_dir": str(tmp_path / "runs"), "data_dir": str(tmp_path / "data"),
        "ledger_dir": str(tmp_path / "ledger"), "scale": "tiny",
        "episodes": {"train": 4, "val": 2, "test": 2}, "mini_clip_checkpoint": str(checkpoint),
        "seeds": [0], "finetune_epochs": 1, "max_epochs": 1,
        "fit_overrides": {"model.init_args.optim.weight_decay": 0.0001}, "eval_episodes": 2,
        "eval_batch_size": 2, "eval_env_kwargs": {"max_episode_steps": 10},
        "cycle": {"levels": 2, "attempts": 2}, "reward_map_levels": 1,
        "return_sensitivity": 8, "cache_dir": str(tmp_path / "cache"), "jobs": 2,
    }
    return experiment


def write_experiment(path: Path, experiment: dict) -> Path:
    """``experiment`` as the YAML file ``path``."""
    path.write_text(yaml.safe_dump(experiment, sort_keys=False, allow_unicode=True))
    return path


@pytest.mark.slow
def test_a_tiny_two_task_experiment_end_to_end_through_the_cli(tmp_path, capsys):
    """Run, cached rerun, per-task method configs, the ledger's records, a rerun on a "new
    machine" (runs, stores and caches deleted) from the ledger alone, a corrupt record
    refused (a stale one: tests/test_jobs.py)."""
    from arp_lightning.errors import read_checkpoint

    config = write_experiment(tmp_path / "tiny.yaml", tiny_experiment(tmp_path))

    main(["experiment", "--config", str(config), "--dry_run", "true"])
    planned = capsys.readouterr().out
    assert "to run   fit ARP-DT+ seed 0 on maze_i " in planned
    assert "to run   evaluate InstructRL seed 0 on Maze III " in planned
    assert "to run   fine-tune maze_ii arp_plus " in planned
    assert " 0 cached" in planned

    main(["experiment", "--config", str(config)])
    out = capsys.readouterr().out
    assert "arp experiment [5/5] results" in out and "Epoch 0" not in out
    runs, ledger = tmp_path / "runs/tiny", tmp_path / "ledger/tiny"
    report = (ledger / "report.md").read_text()
    assert report.startswith("# Tiny")
    for header in ("Maze I test", "Maze III test", "Maze III goal misgen.",
                   "(succ, fail) within a level", "ARP-DT+ >= InstructRL"):
        assert header in report
    assert len((ledger / "results.csv").read_text().splitlines()) == 1 + 4
    assert (runs / "reward_maps/maze_iii/arp_plus/reward_map.json").is_file()
    evaluation = runs / "maze_ii/instructrl/seed_0/maze_iii"
    scores = json.loads((evaluation / "evaluation.json").read_text())
    assert 0.0 <= scores["test/goal_misgeneralization"] <= 1.0
    events = _events(evaluation / "evaluation")
    assert "eval/test/success_rate" in events.Tags()["scalars"]
    assert "cycle/succ_succ_across_levels" in events.Tags()["scalars"] or \
        json.loads((evaluation / "cycle_consistency.json").read_text())[
            "succ_succ_across_levels"] is None
    hparams = events.PluginTagToContent("hparams")
    session = next(c for t, c in hparams.items() if t.endswith("session_start_info"))
    assert b"InstructRL" in session and b"Maze III" in session

    main(["experiment", "--config", str(config), "--dry_run", "true"])
    assert " 0 to run" in capsys.readouterr().out

    def hparam(dataset: str, method: str, name: str) -> float:
        ckpt = runs / dataset / f"{method}/seed_0/checkpoints/final.ckpt"
        return read_checkpoint(ckpt, "ckpt")["hyper_parameters"]["optim"][name]

    assert hparam("maze_ii", "instructrl", "lr") == 0.0007  # Maze III's own configs
    assert hparam("maze_i", "instructrl", "lr") == 0.0005
    for dataset, method in (("maze_i", "arp_dt_plus"), ("maze_ii", "instructrl")):
        assert hparam(dataset, method, "weight_decay") == 0.0001  # the experiment's overrides

    record = json.loads((ledger / "jobs/maze_iii/instructrl/seed_0.json").read_text())
    assert record["job"] == "evaluate InstructRL seed 0 on Maze III"
    assert record["result"] == {"scores": scores} and record["wall_s"] > 0
    assert record["commit"] and record["machine"] and len(record["fingerprint"]) == 16
    upstream = record["upstream_wall_s"]  # what the result cost: its fit, labels, collections
    assert upstream["fit InstructRL seed 0 on maze_ii"] > 0
    assert {"label maze_ii arp", "collect maze_ii/train"} <= set(upstream)
    assert "## Cost (wall time of the jobs behind these records)" in report
    assert re.search(r"\| fit \| 4 \| [\d,]+ \|", report)  # each fit once
    cycle = json.loads((ledger / "jobs/maze_iii/instructrl/seed_0.cycle.json").read_text())
    assert set(cycle["result"]["table"]) >= {"succ_succ_across_levels"}
    assert (ledger / "jobs/maze_iii/reward_map/arp_plus/reward_map_arp_MazeIII-test-v0.png"
            ).is_file()
    assert "](jobs/maze_iii/reward_map/arp_plus/reward_map_arp_MazeIII-test-v0.png)" in report
    # the compared hidden states, per method on their first two components, beside Table 3
    projection = cycle["result"]["table"]["projection"]
    assert projection and all(len(p) == 2 for t in projection for p in t["points"])
    assert {t["success"] for t in projection} <= {True, False}
    assert (ledger / "cycle_maze_iii.png").is_file()
    assert "![hidden states on Maze III](cycle_maze_iii.png)" in report
    # one return sensitivity per return-conditioned agent, read by the report
    sensitivity = json.loads((ledger / "jobs/maze_i/arp_dt_plus/seed_0.return_sensitivity.json"
                              ).read_text())["result"]["sensitivity"]
    assert set(sensitivity) == {"permuted", "shifted", "frame"}
    assert not (ledger / "jobs/maze_ii/instructrl/seed_0.return_sensitivity.json").exists()
    assert "## Return sensitivity: does the action read R_t?" in report
    assert f"| ARP-DT+ | tv | {sensitivity['permuted']['tv']:.3f} |" in report

    csv = (ledger / "results.csv").read_text()
    for folder in ("runs", "data", "cache"):  # a new machine: only the ledger is left
        shutil.rmtree(tmp_path / folder)
    main(["experiment", "--config", str(config)])
    out = capsys.readouterr().out
    assert " done in " not in out.replace("arp experiment: done in", "")  # no job redone
    assert "evaluate InstructRL seed 0 on Maze III: recorded in the ledger, skipped" in out
    assert "fit ARP-DT+ seed 0 on maze_i: not needed (what depends on it is recorded)" in out
    assert (ledger / "report.md").read_text() == report
    assert (ledger / "results.csv").read_text() == csv
    assert not (tmp_path / "data").exists()
    # one task's share of the file: its report still covers every run the ledger has
    main(["experiment", "--config", str(config), "--only_tasks", '["Maze I"]'])
    capsys.readouterr()
    assert (ledger / "report.md").read_text() == report

    corrupt = ledger / "jobs/maze_i/reward_map/arp.json"
    corrupt.write_text("{")
    with pytest.raises(SystemExit, match=rf"^arp experiment: error: {re.escape(str(corrupt))}: "
                                         r"not a readable ledger record \(.+\); delete it to "
                                         r"redo its job$"):
        main(["experiment", "--config", str(config), "--dry_run", "true"])


def hold_the_lock(path: str, held, release) -> None:
    from arp_lightning.store import StoreLock

    with StoreLock([path], exclusive=True):
        held.set()
        release.wait()


def test_a_second_experiment_on_a_busy_out_dir_stops_at_once_and_writes_nothing(tmp_path):
    out = tmp_path / "runs"
    fork = multiprocessing.get_context("fork")  # another process, started at once
    held, release = fork.Event(), fork.Event()
    holder = fork.Process(target=hold_the_lock, args=(str(out), held, release))
    holder.start()
    try:
        assert held.wait(60)
        with pytest.raises(SystemExit, match=rf"^arp quickstart: error: {re.escape(str(out))}: "
                                             rf"in use by `.+`, pid {holder.pid}; wait for it "
                                             r"to finish, then rerun$"):
            main(["quickstart", "--out_dir", str(out), "--data_dir", str(tmp_path / "data")])
    finally:
        release.set()
        holder.join()
    assert sorted(p.name for p in tmp_path.iterdir()) == []


class StopAt(pl.Callback):
    """Writes the step a fit starts at into ``started``; fails after optimizer step ``step``
    (a fit killed there)."""

    def __init__(self, started: str, step: int = 0):
        self.started, self.step = started, step

    def on_train_start(self, trainer, pl_module):
        with open(self.started, "a") as f:
            f.write(f"{trainer.global_step}\n")

    def on_train_batch_end(self, trainer, *args):
        if trainer.global_step == self.step:
            raise RuntimeError(f"stopped at step {self.step}")


def test_a_step_budget_stops_where_it_says_and_a_stopped_fit_goes_on_from_there(tmp_path):
    checkpoints, log = tmp_path / "checkpoints", tmp_path / "started"
    args = ["fit", "--model", "tests.tiny_lightning.TinyRegression", "--data",
            "tests.tiny_lightning.RandomData", "--trainer.logger=false",  # 4 steps an epoch
            "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
            f"--trainer.default_root_dir={tmp_path}",
            *budget_arguments(1, 7, 2, checkpoints)]  # 7 steps, a checkpoint every 2

    def stop_at(step: int) -> str:
        return ("--trainer.callbacks+=" + json.dumps(
            {"class_path": "tests.test_experiment.StopAt",
             "init_args": {"started": str(log), "step": step}}))

    with pytest.raises(RuntimeError, match="stopped at step 5"):
        steps.fit([*args, stop_at(5)], str(checkpoints))
    assert torch.load(checkpoints / "last.ckpt", weights_only=False)["global_step"] == 4
    result = steps.fit([*args, stop_at(0)], str(checkpoints))
    assert log.read_text() == "0\n4\n"  # the rerun went on from step 4
    assert torch.load(result["ckpt"], weights_only=False)["global_step"] == 7
    assert result["ckpt"] == str(checkpoints / "final.ckpt")


def test_a_test_env_with_its_own_instruction_gets_it_and_random_text_keeps_its_own():
    import torch

    from arp_lightning.encoder import build_encoder
    from arp_lightning.evaluation.evaluate import Deployment
    from arp_lightning.models.arp_dt import ARPDecisionTransformer
    from arp_lightning.reward import RewardModel, build_reward

    encoder = build_encoder({"name": "mini_clip", "checkpoint": None})
    cosine = build_reward({"name": "cosine", "scale": 100.0})
    task = "The goal is to collect the coin."
    deployment = Deployment(RewardModel(encoder, cosine, task), {"instruction": task}, 0.5, {},
                            task)
    bluegem = deployment.new_instruction("arp/CoinRunBluegem-test-v0", {})
    assert bluegem == "The goal is to collect the blue gem."
    assert deployment.new_instruction("arp/CoinRun-test-v0", {}) is None  # the task's own
    swapped = deployment.with_instruction(bluegem)
    assert swapped.reward_model.target == bluegem == swapped.label_attrs["instruction"]
    random_text = Deployment(RewardModel(encoder, cosine, "The sky is blue."),
                             {"instruction": "The sky is blue."}, 0.5, {}, task)
    assert random_text.with_instruction(bluegem) is random_text

    policy = ARPDecisionTransformer(
        obs_encoder=TINY_POLICY, conditioning="text", instruction=task,
        text_encoder={"name": "mini_clip", "checkpoint": None}, transformer={"width": 16})
    trained = policy.instruction_embedding.clone()
    with deployment.instructed(policy, bluegem):
        assert not torch.equal(policy.instruction_embedding, trained)
        assert torch.allclose(policy.instruction_embedding, encoder.encode_text([bluegem])[0])
    assert torch.equal(policy.instruction_embedding, trained)


def test_augmented_cached_tokens_make_the_base_label_cache_their_copies():
    from arp_lightning.experiments.labels import label_caches
    from arp_lightning.experiments.spec import Method

    jitter = {"brightness": 0.3, "contrast": 0.3, "saturation": 0.3, "hue": 0.05, "degrees": 5}
    patches = {"obs_encoder": {"name": "frozen_patch_tokens"}}

    def method(name, model, **data):
        return Method(name, (), "arp", model, data, {})

    plain = method("BC", patches, features="mini_clip_patches")
    jittered = method("ARP-DT", patches, features="mini_clip_patches", augment=jitter)
    assert label_caches([plain]) == {"patch_tokens": "mini_clip_patches"}
    assert label_caches([plain, jittered]) == {"patch_tokens": "mini_clip_patches",
                                               "augment_patch_tokens": jitter}
    other = method("InstructRL", patches, features="mini_clip_patches",
                   augment={**jitter, "degrees": 0})
    with pytest.raises(ConfigError, match="methods.InstructRL: data.init_args.augment differs "
                                          "from another method's"):
        label_caches([jittered, other])
    pooled = method("GC-DT", {"obs_encoder": {"name": "frozen_features"}}, features="mini_clip",
                    augment=jitter)
    with pytest.raises(ConfigError, match="methods.GC-DT: data.init_args.augment on cached "
                                          "'embedding' features"):
        label_caches([pooled])


@pytest.mark.parametrize("method", ["arp_dt", "arp_dt_plus", "instructrl"])
def test_coinruns_methods_read_the_augmented_copies_its_label_config_caches(method):
    from arp_lightning.experiments.spec import _init_args

    label = yaml.safe_load((ROOT / "configs/tasks/coinrun/label.yaml").read_text())
    paper_main = (str(ROOT / "configs/tasks/coinrun/fit.yaml"),
                  str(ROOT / f"configs/methods/{method}.yaml"),
                  str(ROOT / "configs/tasks/coinrun/augment.yaml"))
    _, data = _init_args(paper_main, "methods.x")
    assert data["features"] == label["caches"]["patch_tokens"]
    assert data["augment"] == label["caches"]["augment_patch_tokens"]
    # the GPU overlay augments the frames themselves instead, with the same augmentation
    _, online = _init_args((*paper_main, str(ROOT / "configs/tasks/coinrun/online_augment.yaml")),
                           "methods.x")
    assert online["features"] is None and online["augment"] == data["augment"]
