"""What an experiment's evaluations play, and what sharing an env between tasks saves
(issue 37: CoinRun-bluegem's training env is CoinRun's, Maze III's is Maze II's).

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_planned_evaluations.py \\
        configs/experiments/paper_main.yaml [--scale learn]

From the experiment's plan (as its dry run makes it) and its ledger's records: per task, the
episode-steps its evaluation jobs play (episodes x mean episode length per env, from the
records) and those it would play if every task replayed all of its envs; the recorded wall
time of the evaluation jobs, where a record was made by the job as planned now (records
re-keyed from a job that played more envs are counted apart). Episode-steps are the measure
that does not depend on the machine's load: a job's wall time does.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict


def planned(config: str, scale: str) -> list:
    """The plan's runs, captured from the experiment's dry run."""
    from arp_lightning.cli import run
    from arp_lightning.experiments import runner

    plans, build = [], runner.build_plan
    runner.build_plan = lambda *a: plans.append(build(*a)) or plans[-1]
    try:
        run(["experiment", "--config", config, "--config",
             f"configs/experiments/scales/{scale}.yaml", "--dry_run", "true"])
    finally:
        runner.build_plan = build
    return plans[0].runs


def main() -> None:
    from arp_lightning.pipeline import lineage

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--scale", default="learn")
    args = parser.parse_args()
    runs = planned(args.config, args.scale)
    steps: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])  # task -> [shared, all]
    walls = {"as planned": [0.0, 0], "re-keyed": [0.0, 0]}
    counted = set()
    for run in runs:
        for env, job in run.evaluations.items():
            entry = job.record.entry(lineage(job))
            if entry is None:
                continue
            scores = entry["result"]["scores"]
            played = scores["episodes"] * scores[f"{env}/episode_length"]
            steps[run.task.name][1] += played
            if job.record.path.parent.parent.name == run.task.slug:  # the task's own job
                steps[run.task.name][0] += played
            if job not in counted:
                counted.add(job)
                kind = "re-keyed" if "rekeyed_from" in entry else "as planned"
                walls[kind][0] += entry["wall_s"]
                walls[kind][1] += 1
    print("| task | episode-steps played | replaying every env | saved |\n|---|---|---|---|")
    for task, (shared, every) in steps.items():
        print(f"| {task} | {shared:,.0f} | {every:,.0f} | {1 - shared / every:.1%} |")
    shared, every = (sum(v[i] for v in steps.values()) for i in (0, 1))
    print(f"| all | {shared:,.0f} | {every:,.0f} | {1 - shared / every:.1%} |")
    print(json.dumps({"episode_steps": {"shared": round(shared), "every_env": round(every)},
                      "recorded_wall_s": {k: {"seconds": round(v[0], 1), "jobs": v[1]}
                                          for k, v in walls.items()}}))


if __name__ == "__main__":
    main()
