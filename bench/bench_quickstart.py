"""Wall time of ``make quickstart`` on a fresh clone, stage by stage (the 11-minute target).

    python3 bench/bench_quickstart.py [--repo .] [--keep /tmp/quickstart_clone]

Clones the repository's HEAD into a new folder (no ``.venv``, no stores, no runs; the
mini-CLIP ships in the repository), runs ``make quickstart`` there, timestamps every output
line and prints a Markdown table: install, start-up and collection, labelling and
fine-tuning, the fit and evaluate jobs (with the sum of each kind's own run times) and the
total. The whole output goes to ``<clone>/bench_quickstart.log``.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STAGE = re.compile(r"arp quickstart \[(\d+)/(\d+)\]")
JOB = re.compile(r"arp quickstart:\s+(fit|evaluate) .* done in (\d+) s")


def timed_lines(command: list[str], cwd: Path, log: Path) -> list[tuple[float, str]]:
    """Run ``command``; every line of its merged stdout/stderr with seconds since the start."""
    began = time.monotonic()
    lines = []
    with open(log, "w") as out, subprocess.Popen(
        command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        errors="replace",
    ) as process:
        for line in process.stdout:
            out.write(line)
            lines.append((time.monotonic() - began, line.rstrip("\n")))
    if process.returncode:
        sys.exit(f"{' '.join(command)} failed with exit code {process.returncode}; see {log}")
    lines.append((time.monotonic() - began, ""))
    return lines


def stage_table(lines: list[tuple[float, str]]) -> str:
    """Seconds per stage, from the quickstart's ``[k/N]`` announcements."""
    starts: dict[int, float] = {}
    job_seconds = {"fit": 0, "evaluate": 0}
    launched = next(t for t, line in lines if line.endswith("bin/arp quickstart"))
    for t, line in lines:
        if (m := STAGE.search(line)) and int(m.group(1)) not in starts:
            starts[int(m.group(1))] = t
        if m := JOB.search(line):
            job_seconds[m.group(1)] += int(m.group(2))
    total = lines[-1][0]
    last = max(starts)
    with_finetune = last == 5
    jobs_stage = 4 if with_finetune else 3
    rows = [
        ("install (.venv, torch, -e .[dev])", launched),
        ("start-up + collect", starts[2] - launched),
        ("label" + (", fine-tune, relabel" if with_finetune else ""),
         starts[jobs_stage] - starts[2]),
        (f"fit + evaluate jobs (own times: fits {job_seconds['fit']} s, evaluations "
         f"{job_seconds['evaluate']} s)", starts[last] - starts[jobs_stage]),
        ("results table and report", total - starts[last]),
        ("**total**", total),
    ]
    table = ["| stage | wall |", "|---|---|"]
    table += [f"| {name} | {int(s) // 60}:{int(s) % 60:02d} |" for name, s in rows]
    return "\n".join(table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, default=Path(__file__).resolve().parents[1])
    parser.add_argument("--keep", type=Path, default=None,
                        help="clone here (must not exist) and keep it; default: a temp folder")
    args = parser.parse_args()
    clone = args.keep or Path(tempfile.mkdtemp(prefix="arp_quickstart_")) / "clone"
    subprocess.run(["git", "clone", "--quiet", str(args.repo), str(clone)], check=True)
    log = clone / "bench_quickstart.log"
    lines = timed_lines(["make", "quickstart"], clone, log)
    print(stage_table(lines))
    print(f"\nlog: {log}")


if __name__ == "__main__":
    main()
