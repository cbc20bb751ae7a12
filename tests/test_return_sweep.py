"""The target-return sweep (paper, section 3.2; the Decision Transformer's plot of success
against R_0): ``arp evaluate --return_quantiles``, its JSON entries and figure, its refusal
for a policy without a return, and the experiment's ``return_sweep``, which only
return-conditioned methods' evaluations get."""

import json

import lightning.pytorch as pl
import pytest
import torch

from arp_lightning.errors import ConfigError
from arp_lightning.evaluation.evaluate import RolloutSettings
from arp_lightning.evaluation.return_sweep import SweepPoint, span_text, sweep_quantiles
from arp_lightning.experiments.report import SeedRun, experiment_report
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from arp_lightning.stages.evaluate import evaluate, return_sensitivity
from arp_lightning.store import TrajectoryStore, write_step_group
from tests.test_evaluation import LABEL
from tests.tiny_store import write_tiny_store

ENVS = {"train": "arp/MazeI-train-v0", "test": "arp/MazeI-test-v0"}
TINY_CNN = {"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2}


def tiny_checkpoint(folder, label="arp", **model):
    """A one-step fit of a tiny policy on a store whose episode returns R_0 are 3, 6, 2, 5
    (the label's), saved with its DataModule as ``arp fit`` saves it."""
    from arp_lightning.data.datamodule import TrajectoryDataModule

    store = write_tiny_store(folder / "train.h5", size=64)
    returns = TrajectoryStore(store).read("labels/arp/return")
    write_step_group(store, "labels", "arp", {"reward": returns, "return": returns}, LABEL)
    torch.manual_seed(0)
    policy = ARPDecisionTransformer(obs_encoder=TINY_CNN, transformer={"width": 16, "heads": 2},
                                    **model)
    trainer = pl.Trainer(max_steps=1, logger=False, enable_checkpointing=False,
                         enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(policy, datamodule=TrajectoryDataModule(str(store), label=label, num_workers=0))
    trainer.save_checkpoint(folder / "tiny.ckpt")
    return str(folder / "tiny.ckpt")


def evaluated(ckpt, out, **options):
    rollout = RolloutSettings(cache_dir=str(out.parent.parent / "cache"),
                              env_kwargs={"max_episode_steps": 6}, batch_size=3)
    return evaluate(ckpt, ENVS, episodes=3, videos=0, out=str(out), rollout=rollout, **options)


def test_the_sweep_scores_each_quantile_and_leaves_the_evaluation_as_it_was(tmp_path, capsys,
                                                                             monkeypatch):
    from arp_lightning.evaluation import evaluate as evaluation

    ckpt = tiny_checkpoint(tmp_path)
    plain = evaluated(ckpt, tmp_path / "plain/evaluation.json")
    started, play = [], evaluation.rollout
    monkeypatch.setattr(evaluation, "rollout", lambda policy, env_id, levels, online, *a, **k:
                        started.append(online.initial_return) or play(policy, env_id, levels,
                                                                      online, *a, **k))
    swept = evaluated(ckpt, tmp_path / "swept/evaluation.json", return_quantiles=[0.9, 0.0])
    # the evaluation from the 0.9 quantile, then per quantile both envs from its R_0
    assert started == pytest.approx([5.7, 5.7, 2.0, 2.0, 5.7, 5.7])
    assert {k: v for k, v in swept.items() if k != "return_sweep"} == plain
    assert json.loads((tmp_path / "swept/evaluation.json").read_text()) == swept
    assert (tmp_path / "swept/return_sweep.png").is_file()
    assert not (tmp_path / "plain/return_sweep.png").exists()
    for env in ENVS:
        record = swept["return_sweep"][env]
        points = record["points"]
        assert [p["quantile"] for p in points] == [0.0, 0.9]  # sorted: R_0 increases
        assert [p["initial_return"] for p in points] == pytest.approx([2.0, 5.7])
        assert set(points[0]) == {"quantile", "initial_return", "success_rate",
                                  "expert_normalized_score", "goal_misgeneralization", "length"}
        success = [p["success_rate"] for p in points]
        assert record["success_span"] == max(success) - min(success)
        # R_0 at the evaluation's own quantile replays the evaluation
        assert points[1]["success_rate"] == plain[f"{env}/success_rate"]
        assert points[1]["length"] == plain[f"{env}/episode_length"]
        assert points[1]["goal_misgeneralization"] == plain[f"{env}/goal_misgeneralization"]
    out = capsys.readouterr().out
    assert "arp evaluate: return sweep test: success " in out and " over R_0 2.00 -> 5.70 " in out


def test_the_mean_reward_control_reaches_every_rollout_and_the_json(tmp_path, monkeypatch):
    from arp_lightning.evaluation import evaluate as evaluation

    ckpt = tiny_checkpoint(tmp_path)  # rewards = the returns-to-go: their mean is 45 / 16
    constants, play = [], evaluation.rollout
    monkeypatch.setattr(evaluation, "rollout", lambda policy, env_id, levels, online, *a, **k:
                        constants.append(online.constant_reward) or play(policy, env_id, levels,
                                                                         online, *a, **k))
    plain = evaluated(ckpt, tmp_path / "plain/evaluation.json")
    control = evaluated(ckpt, tmp_path / "mean/evaluation.json", online_rewards="mean",
                        return_quantiles=[0.5])
    assert constants == [None, None] + [pytest.approx(45 / 16)] * 4
    assert "online_rewards" not in plain and control["online_rewards"] == "mean"
    assert json.loads((tmp_path / "mean/evaluation.json").read_text()) == control


def test_the_sweep_is_logged_to_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    evaluated(tiny_checkpoint(tmp_path), tmp_path / "run/evaluation.json",
              return_quantiles=[1.0])
    events = EventAccumulator(str(tmp_path / "run/evaluation")).Reload()
    assert "return_sweep" in events.Tags()["images"]
    assert "return_sweep/test/success_span" in events.Tags()["scalars"]


@pytest.mark.parametrize("label, model", [
    (None, {"conditioning": "none"}),  # BC without a label
    ("arp", {"conditioning": "text", "instruction": "collect the cheese",  # InstructRL
             "text_encoder": {"name": "mini_clip", "checkpoint": None}}),
])
def test_a_policy_without_a_return_is_refused_in_one_line(tmp_path, label, model):
    """By the return sweep of ``arp evaluate`` and by ``arp return-sensitivity`` alike."""
    ckpt = tiny_checkpoint(tmp_path, label, return_loss={"weight": 0.0}, **model)
    refused = (rf"the policy of .*tiny.ckpt is conditioned on '{model['conditioning']}', not "
               r"on a return R_t; {} needs a return-conditioned one \(ARP-DT, GC-DT, "
               r"ARP-RSSM\)$")
    with pytest.raises(ConfigError, match="^return_quantiles: " + refused.format("a return sweep")):
        evaluated(ckpt, tmp_path / "run/evaluation.json", return_quantiles=[0.5])
    out = tmp_path / "run/return_sensitivity.json"
    with pytest.raises(ConfigError, match="^ckpt: " + refused.format("the return sensitivity")):
        return_sensitivity(ckpt, windows=4, out=str(out))
    assert not (tmp_path / "run").exists()  # refused before anything is played or measured


@pytest.mark.parametrize("given", [[], [0.5, 1.5], [-0.1]])
def test_quantiles_outside_zero_one_are_one_line(given):
    with pytest.raises(ConfigError, match=r"^return_quantiles: give quantiles in \[0, 1\]"):
        sweep_quantiles(given)


def test_the_span_line_reads_from_the_lowest_to_the_highest_target():
    points = [SweepPoint(0.1, 0.12, 0.30, 0.3, 0.1, 40.0),
              SweepPoint(0.5, 0.5, 0.25, 0.25, 0.2, 40.0),
              SweepPoint(1.0, 0.95, 0.42, 0.42, 0.0, 30.0)]
    assert span_text(points) == "success 0.30 -> 0.42 over R_0 0.12 -> 0.95 (span 0.17)"


def planned_runs(monkeypatch, args):
    """The runs of ``arp quickstart <args> --dry_run true`` (ARP-DT, ARP-DT+, InstructRL on
    Maze I, seeds 0 and 1) and every job's key."""
    from arp_lightning.cli import main
    from arp_lightning.experiments import runner
    from arp_lightning.pipeline import lineage

    plans, build = [], runner.build_plan
    monkeypatch.setattr(runner, "build_plan", lambda *a: plans.append(build(*a)) or plans[-1])
    main(["quickstart", "--out_dir", "/nonexistent/runs", "--data_dir", "/nonexistent/data",
          *args, "--dry_run", "true"])
    (plan,) = plans
    return plan.runs, {job.name: lineage(job) for job in plan.jobs}


def test_an_experiments_sweep_reaches_only_return_conditioned_evaluations(monkeypatch, capsys):
    plain_runs, plain_keys = planned_runs(monkeypatch, [])
    runs, keys = planned_runs(monkeypatch, ["--return_sweep", "[0.5, 1.0]"])
    swept = set()
    for run in runs:
        kwargs = run.evaluations["test"].args([{"ckpt": "final.ckpt"}])[2]
        if "return_quantiles" in kwargs:
            assert kwargs["return_quantiles"] == [0.5, 1.0]
            swept.add(run.evaluations["test"].name)
    assert {run.method.name for run in runs if run.evaluations["test"].name in swept} == {"ARP-DT",
                                                                              "ARP-DT+"}
    assert {name for name in keys if keys[name] != plain_keys[name]} == swept
    assert all("return_quantiles" not in run.evaluations["test"].args([{"ckpt": "x"}])[2]
               for run in plain_runs)
    capsys.readouterr()


def test_the_report_shows_success_at_each_quantile_and_the_span(tmp_path):
    def evaluation(seed, test_success):
        points = [{"quantile": q, "initial_return": r, "success_rate": s,
                   "expert_normalized_score": s, "goal_misgeneralization": None, "length": 9.0}
                  for q, r, s in zip((0.1, 0.9), (0.2, 0.8), test_success, strict=True)]
        span = max(test_success) - min(test_success)
        return {"seed": seed, "test/expert_normalized_score": test_success[1],
                "return_sweep": {"test": {"success_span": span, "points": points}}}

    runs = {"Maze I": {"ARP-DT": [SeedRun(0, evaluation(0, (0.2, 0.4))),
                                  SeedRun(1, evaluation(1, (0.2, 0.6)))],
                       "InstructRL": [SeedRun(0, {"seed": 0,
                                                  "test/expert_normalized_score": 0.3})]}}
    experiment_report(tmp_path, runs)
    text = (tmp_path / "report.md").read_text()
    assert "\n".join([
        "| method | env | q 0.1 | q 0.9 | span |",
        "|---|---|---|---|---|",
        "| ARP-DT | test | 20.0 ± 0.0 (R_0 0.200) | 50.0 ± 10.0 (R_0 0.800) | 30.0 ± 10.0 |",
    ]) in text
    assert "![success against the target return](return_sweep.png)" in text
    assert (tmp_path / "return_sweep.png").is_file()
    experiment_report(tmp_path / "none", {"Maze I": {"InstructRL": runs["Maze I"]["InstructRL"]}})
    assert "target return" not in (tmp_path / "none/report.md").read_text()
    assert not (tmp_path / "none/return_sweep.png").exists()
