"""The Pick Up Cup experiment runs the paper's RLBench settings (section 4.2, appendix D):
four seeds and the target return at the 50% quantile of the training returns, in its
evaluations and cycle-consistency, while the other tasks keep the 90% default."""

from pathlib import Path

import pytest

import arp_lightning.experiments.runner as runner
from arp_lightning.cli import main
from arp_lightning.errors import ConfigError
from arp_lightning.experiments.spec import parse_tasks
from arp_lightning.fingerprint import file_digest

ROOT = Path(__file__).parent.parent


def planned(monkeypatch, name: str, scale: str = "cpu"):
    """The plan of ``configs/experiments/<name>.yaml`` at ``scale`` (a dry run)."""
    plans, build = [], runner.build_plan
    monkeypatch.setattr(runner, "build_plan", lambda *a: plans.append(build(*a)) or plans[-1])
    main(["experiment", "--config", str(ROOT / f"configs/experiments/{name}.yaml"), "--config",
          str(ROOT / f"configs/experiments/scales/{scale}.yaml"), "--dry_run", "true",
          "--out_dir", "/nonexistent/runs", "--data_dir", "/nonexistent/data",
          "--ledger_dir", "/nonexistent/ledger"])
    (plan,) = plans
    return plan


def run_arguments(fit) -> list[str]:
    """The ``arp fit`` arguments a fit job runs with (its key holds the configs' digests)."""
    return fit.args([{"instruction": None}])[0]


def test_pickup_cup_runs_four_seeds_and_deploys_from_the_median_return(monkeypatch, capsys):
    plan = planned(monkeypatch, "pickup_cup")
    assert sorted({run.seed for run in plan.runs}) == [0, 1, 2, 3]
    for run in plan.runs:
        assert run.evaluations["test"].settings[0]["quantile"] == 0.5
        assert run.cycle is None or run.cycle.settings[0]["quantile"] == 0.5
    maze = planned(monkeypatch, "paper_main")
    assert all(run.evaluations["test"].settings[0]["quantile"] == 0.9 for run in maze.runs)


def test_recovery_stores_are_collected_anew_for_their_intended_actions_and_no_others(
        monkeypatch):
    """The collections of an expert that records its intended moves say so in their
    fingerprints; the Procgen-like tasks' experts record none."""
    def collects(name):
        phases = dict(planned(monkeypatch, name).phases)
        return phases["collect expert demonstrations"]

    for job in collects("pickup_cup"):
        assert job.settings[-1] == {"intended_actions": True, "keep_failures": False}
    for job in collects("paper_main"):
        assert job.settings[-1] == {"intended_actions": False, "keep_failures": False}


def test_the_mixed_pilot_keeps_the_episodes_that_lift_the_distractor(monkeypatch, tmp_path):
    """A collect config's keep_failures reaches the experiment's collections (and their
    fingerprints)."""
    from arp_lightning.experiments.steps import collect_split
    from arp_lightning.store import TrajectoryStore

    phases = dict(planned(monkeypatch, "pickup_cup_mixed_pilot").phases)
    jobs = {job.name: job for job in phases["collect expert demonstrations"]}
    mixed, clean = jobs["collect pickup_cup_dev_mixed/train"], jobs["collect pickup_cup_dev/train"]
    assert mixed.settings[-1] == {"intended_actions": True, "keep_failures": True}
    assert clean.settings[-1] == {"intended_actions": True, "keep_failures": False}
    assert mixed.args(None)[-2] is True and clean.args(None)[-2] is False  # then max_length
    always = {"name": "pickup_cup_script", "distractor_fraction": 1.0}
    collect_split(str(tmp_path), "arp/PickUpCup-dev-near-v0", always, {}, "train",
                  {"episodes": 2, "seed": 0}, keep_failures=True)
    store = TrajectoryStore(tmp_path / "train.h5")
    assert store.num_episodes == 2 and not store.read("episodes/success").any()
    store.close()


def test_the_world_models_train_twice_a_scales_step_budget_and_keep_its_epochs(monkeypatch):
    def budgets(name, scale):
        fits = {job for run in planned(monkeypatch, name, scale).runs
                for job in run.evaluations["test"].deps}
        return {arg for fit in fits for arg in fit.settings[0]
                if arg.startswith(("--trainer.max_steps", "--trainer.max_epochs"))}

    assert budgets("pickup_cup", "learn") == {"--trainer.max_steps=2400",
                                              "--trainer.max_epochs=-1"}
    assert budgets("pickup_cup_keypoints", "learn") == budgets("pickup_cup", "learn")
    assert budgets("paper_main", "learn") == {"--trainer.max_steps=1200",
                                              "--trainer.max_epochs=-1"}
    assert budgets("pickup_cup", "cpu") == budgets("paper_main", "cpu")  # epochs, untouched
    for bad in (0, -1, "twice", True):
        with pytest.raises(ConfigError, match=r"tasks.Pick Up Cup.step_budget: expected a "
                                              r"positive multiple of the scale's max_steps"):
            parse_tasks({"Pick Up Cup": {"data": str(ROOT / "configs/tasks/pickup_cup/data.yaml"),
                                         "fit": str(ROOT / "configs/tasks/pickup_cup/fit.yaml"),
                                         "step_budget": bad}}, Path("/nonexistent"), None)


def test_a_quantile_outside_zero_to_one_is_one_line(tmp_path):
    task = {"data": str(ROOT / "configs/tasks/pickup_cup/data.yaml"),
            "fit": str(ROOT / "configs/tasks/pickup_cup/fit.yaml"), "quantile": 50}
    with pytest.raises(ConfigError, match=r"tasks.Pick Up Cup.quantile: expected a number in "
                                          r"\[0, 1\], got 50"):
        parse_tasks({"Pick Up Cup": task}, tmp_path, None)


def test_every_world_model_reads_the_one_pretrained_multi_view_autoencoder(monkeypatch):
    plan = planned(monkeypatch, "pickup_cup")
    phases = dict(plan.phases)
    labelling = next(jobs for name, jobs in phases.items() if name.startswith("label"))
    (pretrain,) = [job for job in labelling if job.name.startswith("pretrain")]
    assert pretrain.name == "pretrain pickup_cup_recovery representation"
    assert "fine-tune CLIP-Adapters with VIP + IDM and relabel (ARP-RSSM+)" in phases
    args = pretrain.args([])[0]
    assert args[:3] == ["fit", "--config", "configs/tasks/pickup_cup/mvmae.yaml"]
    assert "--data.init_args.train=/nonexistent/data/cpu/pickup_cup_recovery/train.h5" in args
    assert not any(a.startswith("--trainer.max_steps") for a in args)  # its own budget
    final = "/nonexistent/runs/cpu/pickup_cup_recovery/pretrain/checkpoints/final.ckpt"
    fits = {job for run in plan.runs for job in run.evaluations["test"].deps}
    assert len(fits) == 12  # 3 methods x 4 seeds, one autoencoder for all
    for fit in fits:
        assert pretrain in fit.deps
        assert f"--model.init_args.vision.mvmae_checkpoint={final}" in fit.settings[0]
        assert "configs/tasks/pickup_cup/mvmae_encoder.yaml" in run_arguments(fit)
        assert file_digest("configs/tasks/pickup_cup/mvmae_encoder.yaml") in fit.settings[0]


def test_the_keypoints_experiment_is_the_paper_one_with_the_dev_splits_encoder(monkeypatch):
    """configs/experiments/pickup_cup_keypoints.yaml: the same runs, seeds, quantile and step
    budget, every fit over the keypoints overlay, and no autoencoder to pretrain."""
    paper, keypoints = planned(monkeypatch, "pickup_cup"), planned(monkeypatch,
                                                                    "pickup_cup_keypoints")
    assert [(r.method.name, r.seed) for r in keypoints.runs] == [(r.method.name, r.seed)
                                                                for r in paper.runs]
    assert all(run.evaluations["test"].settings[0]["quantile"] == 0.5 for run in keypoints.runs)
    assert not any(job.name.startswith("pretrain") for _, jobs in keypoints.phases
                   for job in jobs)
    for fit in {job for run in keypoints.runs for job in run.evaluations["test"].deps}:
        static = run_arguments(fit)
        assert "configs/tasks/pickup_cup/keypoints_encoder.yaml" in static
        assert "configs/tasks/pickup_cup/mvmae_encoder.yaml" not in static
        assert not any(a.startswith("--model.init_args.vision.mvmae_checkpoint")
                       for a in static)


@pytest.mark.parametrize("pretrain, message", [
    ("mvmae.yaml", r"tasks.Pick Up Cup.pretrain: expected \{config: <arp fit config>, into: "),
    ({"config": "configs/tasks/pickup_cup/mvmae.yaml", "into": "mvmae_checkpoint"},
     r"tasks.Pick Up Cup.pretrain.into: expected a key of the fits' model, model.init_args"),
    ({"config": "configs/tasks/pickup_cup/nowhere.yaml", "into": "model.init_args.x"},
     r"tasks.Pick Up Cup.pretrain.config: config file 'configs/tasks/pickup_cup/nowhere.yaml' not "
     r"found"),
    ({"configs": "configs/tasks/pickup_cup/mvmae.yaml", "into": "model.init_args.x"},
     r"tasks.Pick Up Cup.pretrain: unknown field 'configs'; expected one of config, into; did"),
])
def test_a_bad_pretrain_entry_is_one_line(tmp_path, monkeypatch, pretrain, message):
    monkeypatch.chdir(ROOT)
    task = {"data": "configs/tasks/pickup_cup/data_recovery.yaml", "pretrain": pretrain}
    with pytest.raises((ConfigError, FileNotFoundError), match=message):
        parse_tasks({"Pick Up Cup": task}, tmp_path, None)


@pytest.mark.slow
def test_a_tiny_pickup_cup_experiment_pretrains_once_and_fits_on_it(tmp_path, capsys):
    """Recovery demos with both cameras, the autoencoder pretrained through its own config,
    the world model fit on its checkpoint and evaluated, then all of it cached."""
    import yaml

    from arp_lightning.errors import read_checkpoint
    from tests.tiny_clip import located_weights

    tiny_mae = tmp_path / "tiny_mvmae.yaml"
    tiny_mae.write_text(yaml.safe_dump({
        "trainer": {"max_steps": 2, "val_check_interval": 2, "log_every_n_steps": 1,
                    "enable_progress_bar": False},
        "model": {"init_args": {"dim": 16, "depth": 1, "heads": 2, "decoder_dim": 8,
                                "decoder_depth": 1, "decoder_heads": 2, "figures": 1}},
        "data": {"init_args": {"batch_size": 4}}}))
    tiny_rssm = tmp_path / "tiny_rssm.yaml"
    tiny_rssm.write_text(yaml.safe_dump({
        "trainer": {"enable_progress_bar": False, "callbacks": []},
        "model": {"init_args": {"rssm": {"deter": 16, "groups": 4, "classes": 4, "hidden": 16,
                                         "return_embed": 4}}},
        "data": {"init_args": {"batch_size": 4}}}))
    experiment = {
        "title": "Tiny Pick Up Cup",
        "tasks": {"Pick Up Cup": {
            "data": str(ROOT / "configs/tasks/pickup_cup/data_recovery.yaml"),
            "fit": str(ROOT / "configs/tasks/pickup_cup/fit.yaml"),
            "envs": {"train": "arp/PickUpCup-train-v0", "test": "arp/PickUpCup-test-v0"},
            "quantile": 0.5,
            "pretrain": {"config": [str(ROOT / "configs/tasks/pickup_cup/mvmae.yaml"),
                                    str(tiny_mae)],
                         "into": "model.init_args.vision.mvmae_checkpoint"}}},
        "methods": {"RSSM": {"config": [str(ROOT / "configs/methods/rssm.yaml"),
                                        str(ROOT / "configs/tasks/pickup_cup/mvmae_encoder.yaml"),
                                        str(tiny_rssm)]}},
        "out_dir": str(tmp_path / "runs"), "data_dir": str(tmp_path / "data"),
        "episodes": {"train": 3, "val": 2, "test": 1}, "seeds": [0], "max_steps": 2,
        "mini_clip_checkpoint": str(located_weights(tmp_path / "mini_clip.safetensors")),
        "eval_episodes": 1, "eval_batch_size": 1, "eval_env_kwargs": {"max_episode_steps": 2},
        "cache_dir": str(tmp_path / "cache"), "accelerator": "cpu",
    }
    config = tmp_path / "experiment.yaml"
    config.write_text(yaml.safe_dump(experiment))
    main(["experiment", "--config", str(config)])
    first = capsys.readouterr().out
    assert "pretrain pickup_cup_recovery representation done in" in first
    runs = tmp_path / "runs/pickup_cup_recovery"
    final = runs / "pretrain/checkpoints/final.ckpt"
    assert read_checkpoint(final, "ckpt")["global_step"] == 2
    fitted = read_checkpoint(runs / "rssm/seed_0/checkpoints/final.ckpt", "ckpt")
    assert fitted["hyper_parameters"]["vision"]["mvmae_checkpoint"] == str(final)
    scores = (runs / "rssm/seed_0/pick_up_cup/evaluation.json").read_text()
    assert '"test/success_rate"' in scores and '"test/outcome/distractor_lifted"' in scores
    assert "; ended: success " in (runs / "rssm/seed_0/pick_up_cup/evaluate.log").read_text()
    assert "## Pick Up Cup: how the episodes ended (%)" in (
        tmp_path / "runs/report.md").read_text()
    main(["experiment", "--config", str(config)])
    second = capsys.readouterr().out
    assert "pretrain pickup_cup_recovery representation: " in second  # not needed: recorded
    assert " done in " not in second.split("results")[0]  # no job redone
