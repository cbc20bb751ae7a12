"""The report's cost: the wall time of the jobs behind an experiment's records, by stage, and
the machines they ran on (the ledger's ``wall_s`` and ``upstream_wall_s``, each job counted
once however many records it is upstream of)."""

from __future__ import annotations

from typing import Any

from arp_lightning.experiments.seed_stats import markdown_table

STAGES = ("collect", "label", "pretrain", "fine-tune", "fit", "evaluate", "cycle-consistency",
          "return sensitivity", "reward map")


def stage_of(job: str) -> str:
    """The stage a job's name starts with (``fit ARP-DT seed 0 on coinrun`` -> ``fit``)."""
    return next((stage for stage in STAGES if job.startswith(f"{stage} ")), job.split(" ")[0])


def cost_section(entries: list[dict[str, Any]]) -> str:
    """Per stage the jobs and their summed wall time, the total, and the machines; records
    made before the ledger kept upstream times are counted alone (their fits, labels and
    collections are not)."""
    if not entries:
        return ""
    seconds: dict[str, float] = {}
    for entry in entries:
        seconds[entry["job"]] = float(entry["wall_s"])
        for job, upstream in (entry.get("upstream_wall_s") or {}).items():
            seconds.setdefault(job, float(upstream))
    by_stage: dict[str, list[float]] = {}
    for job, wall in seconds.items():
        by_stage.setdefault(stage_of(job), []).append(wall)
    order = {stage: i for i, stage in enumerate(STAGES)}
    rows = [[stage, str(len(walls)), f"{sum(walls):,.0f}"]
            for stage, walls in sorted(by_stage.items(), key=lambda kv: order.get(kv[0], 99))]
    rows.append(["total", str(len(seconds)), f"{sum(seconds.values()):,.0f}"])
    machines = sorted({entry.get("machine") or "unknown" for entry in entries})
    without = sum("upstream_wall_s" not in entry for entry in entries)
    note = (f" {without} of the {len(entries)} records were made before the ledger kept the "
            f"time of the jobs upstream of them: their fits, labels and collections are not "
            f"counted." if without else "")
    return "\n\n".join([
        "## Cost (wall time of the jobs behind these records)",
        "Each job as it ran (jobs of one run share the machine's cores: `jobs` at a time); "
        f"machines: {'; '.join(machines)}.{note}",
        markdown_table(["stage", "jobs", "wall (s)"], rows)])
