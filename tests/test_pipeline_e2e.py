"""One tiny pipeline through the CLI: collect -> label -> fit -> evaluate -> cycle -> report."""

import json
from pathlib import Path

import pytest
import yaml

from arp_lightning.cli import main, run

ROOT = Path(__file__).parent.parent
TINY_POLICY = {"name": "frozen_patch_tokens",
               "encoder": {"name": "mini_clip", "checkpoint": None}, "channels": 4, "out_dim": 16}


@pytest.mark.slow
def test_collect_label_fit_evaluate_report(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "collect.yaml").write_text(yaml.safe_dump({
        "env": "arp/MazeI-train-v0", "expert": "maze_bfs", "out_dir": "data",
        "splits": {"train": {"episodes": 4, "seed": 0},
                   "val": {"episodes": 2, "seed": 1, "start_level": 500, "num_levels": 500}},
    }))
    main(["collect", "--config", "collect.yaml"])
    main(["label", "--stores", "[data/train.h5, data/val.h5]",
          "--encoder", "{name: mini_clip, checkpoint: null}",
          "--caches.patch_tokens", "mini_clip_patches"])
    main([
        "fit", "--config", str(ROOT / "configs/tasks/maze_i/fit.yaml"),
        "--config", str(ROOT / "configs/methods/arp_dt.yaml"),
        "--trainer.max_epochs=1", "--trainer.callbacks=[]", "--trainer.enable_progress_bar=false",
        "--trainer.logger.init_args.save_dir=runs", "--trainer.logger.init_args.version=tiny",
        "--data.init_args.train=data/train.h5", "--data.init_args.val=data/val.h5",
        "--data.init_args.num_workers=0", "--model.init_args.transformer.width=16",
        f"--model.init_args.obs_encoder={json.dumps(TINY_POLICY)}",
    ])
    (ckpt,) = (tmp_path / "runs/tensorboard/tiny/checkpoints").glob("*.ckpt")
    common = ["--ckpt", str(ckpt), "--rollout.env_kwargs", "{max_episode_steps: 10}",
              "--rollout.cache_dir", "cache"]
    scores = run(["evaluate", *common, "--episodes", "2", "--out", "runs/eval/evaluation.json"])
    result = json.loads((tmp_path / "runs/eval/evaluation.json").read_text())
    assert scores == result  # the stage returns the scores it wrote
    for env in ("train", "test"):  # the cheese, Maze I's one object, ends an episode early
        failed = 1.0 - result[f"{env}/success_rate"]
        assert 0.0 <= failed <= 1.0 and failed * 10 <= result[f"{env}/episode_length"] <= 10
        assert (tmp_path / f"runs/eval/reward_curves_{env}.png").is_file()
    assert result["train/goal_misgeneralization"] is None  # Maze I train declares none
    assert 0.0 <= result["test/goal_misgeneralization"] <= 1.0
    table = run(["cycle", *common, "--levels", "2", "--attempts", "2",
                 "--out", "runs/eval/cycle.json"])
    assert table == json.loads((tmp_path / "runs/eval/cycle.json").read_text())
    assert "succ_fail_within_level" in table
    main(["report", "--evaluations", "{ARP-DT: [runs/eval/evaluation.json]}",
          "--out", "runs/report.md"])
    text = (tmp_path / "runs/report.md").read_text()
    assert "| ARP-DT | 0 |" in text and (tmp_path / "runs/scores.png").is_file()
    assert "test goal misgeneralization" in text


def test_the_quickstart_plans_its_shipped_config_which_sets_every_setting(tmp_path, monkeypatch,
                                                                          capsys):
    """`arp quickstart`'s settings are configs/quickstart.yaml (the shipped copy from a folder
    without one), which writes out every field of the experiment's config."""
    from dataclasses import fields

    from arp_lightning.experiments.config import ExperimentConfig

    shipped = yaml.safe_load((ROOT / "configs/quickstart.yaml").read_text())
    assert list(shipped) == [setting.name for setting in fields(ExperimentConfig)]
    monkeypatch.chdir(tmp_path)
    main(["quickstart", "--dry_run", "true"])
    out = capsys.readouterr().out
    assert ("fit and evaluate ARP-DT, ARP-DT+, InstructRL on Maze I (seeds 0, 1; 2 at a time)"
            in out)
    assert out.endswith("22 jobs, 0 cached, recorded or not needed, 22 to run; report "
                        "runs/quickstart/report.md\n")
    assert list(tmp_path.iterdir()) == []  # a dry run writes nothing


def test_quickstart_refuses_an_arp_dt_plus_method_without_fine_tuning(tmp_path):
    import pytest

    from arp_lightning.errors import ConfigError
    from arp_lightning.experiments.config import ExperimentConfig
    from arp_lightning.experiments.runner import experiment

    with pytest.raises(ConfigError, match=r"methods.ARP-DT\+: trains on label 'arp_plus', made "
                                          r"by fine-tuning, but tasks.Maze I has no `finetune`"):
        experiment(ExperimentConfig(
            out_dir=str(tmp_path), data_dir=str(tmp_path / "data"),
            tasks={"Maze I": {"data": str(ROOT / "configs/tasks/maze_i/data.yaml"),
                              "fit": str(ROOT / "configs/tasks/maze_i/fit.yaml")}},
            methods={"ARP-DT+": str(ROOT / "configs/methods/arp_dt_plus.yaml")}))
    assert not (tmp_path / "data").exists()  # refused before any work


@pytest.mark.slow
def test_quickstart_at_a_tiny_scale_resumes_after_a_failed_job_then_is_fully_cached(
        tmp_path, capsys):
    import pytest

    from tests.tiny_clip import located_weights

    checkpoint = located_weights(tmp_path / "mini_clip.safetensors")
    methods = {"ARP-DT": str(ROOT / "configs/methods/arp_dt.yaml"),
               "ARP-DT+": str(ROOT / "configs/methods/arp_dt_plus.yaml"),
               "InstructRL": str(ROOT / "configs/methods/instructrl.yaml")}
    broken = yaml.safe_load(Path(methods["ARP-DT"]).read_text())
    broken["model"]["init_args"]["transformer"]["heads"] = 5  # width 128 is not divisible by 5
    settings = dict(
        out_dir=str(tmp_path / "runs"), data_dir=str(tmp_path / "data"),
        tasks={"Maze I": {"data": str(ROOT / "configs/tasks/maze_i/data.yaml"),
                          "fit": str(ROOT / "configs/tasks/maze_i/fit.yaml"),
                          "finetune": str(ROOT / "configs/tasks/maze_i/finetune.yaml")}},
        episodes={"train": 4, "val": 2, "test": 2}, mini_clip_checkpoint=str(checkpoint),
        methods={"Broken": _yaml(tmp_path / "broken.yaml", broken), "ARP-DT": methods["ARP-DT"]},
        finetune_epochs=1, seeds=[0], max_epochs=1, eval_episodes=2, eval_batch_size=2, jobs=2,
        cache_dir=str(tmp_path / "cache"),
    )
    runs = tmp_path / "runs/maze_i"
    # Both fits start together; Broken fails at once, ARP-DT's fit runs on and is kept, and
    # no job starts after the failure.
    with pytest.raises(RuntimeError, match=r"fit Broken seed 0 on maze_i failed with \w+: .+ "
                                           r"\(all of it in .*broken/seed_0/fit.log\)$"):
        main(["quickstart", "--config", _yaml(tmp_path / "qs.yaml", settings)])
    log = (runs / "broken/seed_0/fit.log").read_text()
    assert "Traceback" in log and ("model.transformer.width (128) must be divisible by "
                                   "model.transformer.heads (5)") in log
    assert (runs / "arp_dt/seed_0/fit.marker.json").is_file()  # it was running: kept
    capsys.readouterr()
    stale = runs / "arp_dt_plus/seed_0/checkpoints/epoch=3-step=9.ckpt"  # an unfinished attempt
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"partial")

    main(["quickstart", "--config", _yaml(tmp_path / "qs.yaml", {**settings, "methods": methods})])
    first = capsys.readouterr().out
    assert not stale.exists()  # a run without a finished marker starts afresh
    # the kept fit is not redone: up to date, or not needed where its evaluation (started
    # before the failure was seen) is already in the ledger
    assert "fit ARP-DT seed 0 on maze_i: " in first
    assert "fit ARP-DT seed 0 on maze_i done in" not in first
    assert "collect maze_i/train: up to date, skipped" in first
    assert "fit ARP-DT+ seed 0 on maze_i done in " in first
    assert "Epoch 0" not in first  # Lightning's bars went to the job logs
    for slug in ("arp_dt", "arp_dt_plus", "instructrl"):
        run = runs / slug / "seed_0"
        assert "Epoch 0" in (run / "fit.log").read_text()
        assert "arp evaluate: test: success" in (run / "maze_i/evaluate.log").read_text()
    report = (tmp_path / "runs/report.md").read_text()
    for method in methods:
        assert f"| {method} | 0 |" in report  # the quickstart's table, per task

    main(["quickstart", "--config", str(tmp_path / "qs.yaml")])
    second = capsys.readouterr().out
    for method in methods:  # every result is in the ledger: their fits are not needed
        assert f"fit {method} seed 0 on maze_i: not needed" in second
        assert f"evaluate {method} seed 0 on Maze I: recorded in the ledger, skipped" in second
    assert " done in " not in second.replace("arp quickstart: done in", "")  # no job ran again
    assert (tmp_path / "runs/report.md").read_text() == report


def _yaml(path: Path, payload: dict) -> str:
    path.write_text(yaml.safe_dump(payload, sort_keys=False))  # methods run in the given order
    return str(path)
