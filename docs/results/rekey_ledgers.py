"""Re-key the committed results ledgers once, after a change that alters how job keys are
computed but not what the jobs compute (issue 36: fingerprints of config contents instead of
config paths, the configs grouped by concern, the stages' and models' settings grouped; issue
35: the diagnostic experiments pin the return scale 1 their records were made at, when the
methods' configs changed to 0.1; issue 37: an env two tasks score with the same agent is
played once, so CoinRun-bluegem's and Maze III's evaluations play only their test env).

    .venv/bin/python docs/results/rekey_ledgers.py --old <commit> [--scale learn] [--check]
        [--experiments oracle_ceiling return_factors]

Name only experiments whose jobs compute what they did: a job that now computes something
else must keep its old key, so that its record is stale and the job runs again.

For every experiment file of ``configs/experiments/`` whose ledger this checkout holds, the
code of ``<commit>`` plans the experiment (in a copy of that commit's tree) and gives each
recorded job's old key; this checkout's code plans it again and gives the new key. A record
whose fingerprint is its job's old key (it was up to date before) gets the new key; a record
that was already stale stays stale. An evaluation that now plays fewer envs (the others are
an earlier task's) keeps only those envs' scores: each env is played with its own seed, so its
scores are what the evaluation of that env alone gives. Records are rewritten atomically;
``--check`` only counts. The same job in both plans is matched by its record's path.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = {  # experiment file -> the ledger folder it sets (ledger_dir)
    "paper_main": "docs/results/paper_main",
    "pickup_cup": "docs/results/pickup_cup",
    "pickup_cup_keypoints": "docs/results/pickup_cup_keypoints",
    "pickup_cup_mixed_pilot": "docs/results/pickup_cup_mixed_pilot",
    "oracle_ceiling": "docs/results/oracle_ceiling",
    "return_factors": "docs/results/return_factors",
    "augment_factors": "docs/results/augment_factors",
}

# Run in a tree of the old commit: plan each experiment as its dry run does and print, for
# every job with a ledger record, the record's path and the job's key (its lineage).
OLD_KEYS = r"""
import json, sys
from arp_lightning import pipeline
from arp_lightning.cli import run

keys = {}

def capture(pipe, phases):
    for _, phase in phases:
        for job in phase:
            if job.record is not None:
                settings = job.settings[0] if isinstance(job.settings[0], dict) else {}
                envs = settings.get("envs") if job.name.startswith("evaluate ") else None
                keys[str(job.record.path)] = [pipeline.lineage(job), envs and list(envs),
                                              job.name]
    return []

pipeline.dry_run_lines = capture
scale = sys.argv[1]
for name in sys.argv[2:]:
    run(["experiment", "--config", f"configs/experiments/{name}.yaml",
         "--config", f"configs/experiments/scales/{scale}.yaml", "--dry_run", "true"])
print("KEYS " + json.dumps(keys))
"""


def old_keys(commit: str, scale: str, names: list[str]) -> dict[str, list]:
    """Record path -> [job key, an evaluation's env names, job name], as the code of
    ``commit`` computes them."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "tree.tar"
        subprocess.run(["git", "archive", "-o", str(archive), commit], cwd=ROOT, check=True)
        tree = Path(tmp) / "tree"
        with tarfile.open(archive) as tar:
            tar.extractall(tree, filter="data")
        # the old tree's plugins under their installed name, ahead of this checkout's
        (tree / "arp_lightning_plugins").symlink_to(tree / "plugins")
        env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
        out = subprocess.run([sys.executable, "-c", OLD_KEYS, scale, *names], cwd=tree,
                             env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.split("KEYS ", 1)[1])


def new_keys(scale: str, names: list[str]) -> dict[str, list]:
    """Record path -> [job key, an evaluation's env names, job name], as this checkout's
    code computes them."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", OLD_KEYS, scale, *names], cwd=ROOT, env=env,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.split("KEYS ", 1)[1])


def rekey(old: dict[str, list], new: dict[str, list], check: bool) -> tuple[int, int, int]:
    """Give every record that matched its old key the new one (an evaluation that plays
    fewer envs now: only theirs kept, under the job's new name, ``rekeyed_from`` the old one,
    whose ``wall_s`` it keeps); returns (re-keyed, already stale, planned by one side only)."""
    from arp_lightning.atomic import write_json_atomic

    moved = stale = unmatched = 0
    for path, (key, _, old_name) in sorted(old.items()):
        record = ROOT / path
        if not record.is_file():
            continue
        if path not in new:
            unmatched += 1
            print(f"not planned any more: {path}")
            continue
        new_key, envs, name = new[path]
        entry = json.loads(record.read_text())
        if entry["fingerprint"] not in (key, new_key):
            stale += 1
            continue
        moved += 1
        if not check and entry["fingerprint"] != new_key:
            renamed = {"job": name, "rekeyed_from": old_name} if name != old_name else {}
            write_json_atomic(record, {**entry, "fingerprint": new_key, **renamed,
                                       "result": played_only(entry["result"], envs)})
    unmatched += len(set(new) - set(old))
    return moved, stale, unmatched


def played_only(result: dict, envs: list[str] | None) -> dict:
    """An evaluation's result with only the scores of ``envs`` (None: all of them)."""
    if envs is None or "scores" not in result:
        return result
    scores = {k: v for k, v in result["scores"].items()
              if "/" not in k or k.split("/", 1)[0] in envs}
    if "return_sweep" in scores:
        scores["return_sweep"] = {e: v for e, v in scores["return_sweep"].items() if e in envs}
    return {**result, "scores": scores}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--old", required=True, help="the commit whose keys the records hold")
    parser.add_argument("--scale", default="learn")
    parser.add_argument("--check", action="store_true", help="count, rewrite nothing")
    parser.add_argument("--experiments", nargs="+", choices=sorted(EXPERIMENTS),
                        default=sorted(EXPERIMENTS), help="the ledgers to re-key (default: all)")
    args = parser.parse_args()
    names = [n for n in args.experiments if (ROOT / EXPERIMENTS[n] / args.scale).is_dir()]
    old, new = old_keys(args.old, args.scale, names), new_keys(args.scale, names)
    moved, stale, unmatched = rekey(old, new, args.check)
    print(f"{'would re-key' if args.check else 're-keyed'} {moved} records, {stale} already "
          f"stale, {unmatched} planned by one side only ({', '.join(names)}, {args.scale})")


if __name__ == "__main__":
    main()
