"""The RL expert: `arp train-expert` trains PPO resumably, the `ppo` expert samples its
actions per level, and `arp collect` keeps only episodes that succeed within a length cap."""

import json
import shutil
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from stable_baselines3 import PPO

from arp_lightning.cli import main
from arp_lightning.expert import run_episode
from arp_lightning.registry import EXPERTS
from arp_lightning.stages.collect import Split, collect
from arp_lightning.stages.train_expert import PPOSettings, train_expert
from arp_lightning.store import TrajectoryStore

ROOT = Path(__file__).resolve().parents[1]
ENV = "arp/MazeI-train-v0"
TINY = PPOSettings(n_envs=2, n_steps=32, batch_size=32, n_epochs=1)
# episodes end within 20 steps, so a few hundred timesteps finish some
SHORT_EPISODES = {"max_episode_steps": 20}
TINY_ARGS = ["--env", ENV, "--ppo.n_envs", "2", "--ppo.n_steps", "32", "--ppo.batch_size", "32",
             "--ppo.n_epochs", "1", "--device", "cpu"]


def _train(out_dir, total_timesteps):
    return train_expert(env=ENV, out_dir=str(out_dir), total_timesteps=total_timesteps, ppo=TINY,
                        env_kwargs=SHORT_EPISODES, checkpoint_every=100, device="cpu")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny PPO agent: 256 timesteps on Maze I (untrained in effect, but a checkpoint)."""
    out = tmp_path_factory.mktemp("ppo")
    _train(out, 256)
    return out


def test_training_writes_checkpoints_progress_and_tensorboard(trained):
    progress = json.loads((trained / "progress.json").read_text())
    assert progress["timesteps"] == progress["total_timesteps"] == 256
    assert progress["episodes"] >= 256 // 20 and 0.0 <= progress["success_rate"] <= 1.0
    assert progress["settings"]["ppo"]["n_steps"] == 32 and progress["wall_seconds"] > 0
    assert PPO.load(trained / "last.zip", device="cpu").num_timesteps == 256
    assert sorted(p.name for p in trained.glob("ppo_*_steps.zip")) == [
        "ppo_100_steps.zip", "ppo_200_steps.zip"]
    assert list((trained / "tensorboard").rglob("events.out.tfevents.*"))
    assert not list(trained.rglob("*.partial"))


def test_a_rerun_resumes_and_a_finished_run_is_skipped(trained, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(trained, out)
    before = json.loads((out / "progress.json").read_text())
    progress = _train(out, 384)
    assert progress["timesteps"] == 384 and progress["wall_seconds"] > before["wall_seconds"]
    assert PPO.load(out / "last.zip", device="cpu").num_timesteps == 384
    assert len(list((out / "tensorboard").iterdir())) == 1  # the same run, continued
    written = (out / "last.zip").stat().st_mtime_ns
    assert _train(out, 384) == progress
    assert "384 timesteps, up to date" in capsys.readouterr().out
    assert (out / "last.zip").stat().st_mtime_ns == written


@pytest.mark.parametrize("args, message", [
    (["--env", "arp/Nope-v0"], "env: unknown env 'arp/Nope-v0'"),
    (["--ppo.batch_size", "30"], "ppo.batch_size: expected a divisor > 1 of the rollout's"),
    (["--ppo.n_envs", "0"], "ppo.n_envs: expected at least 1, got 0"),
    (["--ppo.gamma", "1.5"], r"ppo.gamma: expected a value in \(0, 1\], got 1.5"),
    (["--total_timesteps", "0"], "total_timesteps and checkpoint_every must be at least 1"),
    (["--device", "gpu"], "device: expected auto, cpu, cuda or cuda:<n>, got 'gpu'"),
    (["--env_kwargs", "{frame_size: 32}"], "needs frames of at least 36 pixels a side"),
])
def test_bad_settings_are_one_line(args, message, tmp_path):
    with pytest.raises(SystemExit, match=f"arp train-expert: error: .*{message}") as error:
        main(["train-expert", *TINY_ARGS, "--out_dir", str(tmp_path), "--total_timesteps", "64",
              *args])
    assert "\n" not in str(error.value)


def test_a_run_with_other_settings_is_refused(trained, tmp_path):
    with pytest.raises(ValueError, match="holds a run with ppo.gamma: 0.999, not 0.99"):
        train_expert(env=ENV, out_dir=str(trained), total_timesteps=512,
                     ppo=PPOSettings(n_envs=2, n_steps=32, batch_size=32, n_epochs=1, gamma=0.99),
                     env_kwargs=SHORT_EPISODES, device="cpu")


def _episode(expert, level, max_steps=60):
    env = gymnasium.make(ENV)
    return run_episode(expert, env, options={"level": level}, max_steps=max_steps)


def test_the_expert_samples_actions_and_a_level_replays(trained):
    expert = EXPERTS.build({"name": "ppo", "checkpoint": str(trained / "last.zip")})
    first, again, other = _episode(expert, 3), _episode(expert, 3), _episode(expert, 4)
    assert len(first.actions) == 60 and first.truncated and not first.success
    assert len(np.unique(first.actions)) > 1
    np.testing.assert_array_equal(first.actions, again.actions)
    np.testing.assert_array_equal(first.frames, again.frames)
    assert not np.array_equal(first.actions, other.actions)
    greedy = [int(np.argmax(expert.action_probabilities(frame))) for frame in first.frames[:-1]]
    assert list(first.actions) != greedy  # sampled, not the most probable action


def test_the_deterministic_expert_plays_the_most_probable_action_of_each_frame(trained):
    expert = EXPERTS.build({"name": "ppo", "checkpoint": str(trained / "last.zip"),
                            "deterministic": True})
    episode = _episode(expert, 3, max_steps=10)
    greedy = [int(np.argmax(expert.action_probabilities(frame))) for frame in episode.frames[:-1]]
    assert list(episode.actions) == greedy


def test_expert_errors_are_one_line(trained):
    untrained = EXPERTS.build({"name": "ppo", "checkpoint": "nope.zip"})  # a plan names it
    with pytest.raises(FileNotFoundError, match="ppo: checkpoint: no file 'nope.zip'"):
        run_episode(untrained, gymnasium.make(ENV))
    expert = EXPERTS.build({"name": "ppo", "checkpoint": str(trained / "last.zip")})
    with pytest.raises(ValueError, match=r"takes observations .*\(3, 64, 64\).*\(48, 48, 3\)"):
        run_episode(expert, gymnasium.make(ENV, frame_size=48))


def test_collect_with_the_ppo_expert_caps_every_episode(trained, tmp_path):
    expert = {"name": "ppo", "checkpoint": str(trained / "last.zip")}
    collect(env=ENV, expert=expert, out_dir=str(tmp_path), splits={"train": Split(episodes=3)},
            keep_failures=True, max_length=12)
    store = TrajectoryStore(tmp_path / "train.h5")
    assert store.provenance["max_length"] == 12
    for e in range(store.num_episodes):
        episode = store.episode(e)
        assert len(episode.actions) <= 12
        assert episode.success or (episode.truncated[-1] and len(episode.actions) == 12)


def _collect_planner(out_dir, episodes, max_length=None):
    collect(env=ENV, expert="maze_bfs", out_dir=str(out_dir),
            splits={"train": Split(episodes=episodes, seed=5)}, max_length=max_length)
    return TrajectoryStore(out_dir / "train.h5")


def test_collect_keeps_only_the_successes_within_the_length_cap(tmp_path):
    """The planner's paths on Maze I are 8-48 steps: a cap of 16 drops the longer levels,
    and the levels drawn are the same stream as without the cap."""
    uncapped = _collect_planner(tmp_path / "all", 12)
    lengths = np.diff(uncapped.offsets)
    assert (lengths > 16).any() and (lengths <= 16).sum() >= 3
    capped = _collect_planner(tmp_path / "capped", 3, max_length=16)
    assert capped.success.all() and (np.diff(capped.offsets) <= 16).all()
    np.testing.assert_array_equal(capped.level_seeds, uncapped.level_seeds[lengths <= 16][:3])
    assert "max_length" not in uncapped.provenance  # stores made without the cap keep theirs


def test_a_cap_below_every_path_is_one_line(tmp_path):
    with pytest.raises(ValueError, match="succeeded within 4 steps on only 0 of 3 episodes"):
        _collect_planner(tmp_path, 1, max_length=4)
    with pytest.raises(ValueError, match="max_length must be at least 1"):
        _collect_planner(tmp_path, 1, max_length=0)


def test_an_experiments_collect_job_carries_the_data_configs_length_cap(tmp_path):
    from arp_lightning.experiments.spec import dataset_of
    from arp_lightning.experiments.stage_jobs import collect_job

    config = tmp_path / "data.yaml"
    config.write_text("env: arp/MazeI-train-v0\nexpert: maze_bfs\nmax_length: 16\n"
                      "splits: {train: {episodes: 2, seed: 0}, val: {episodes: 1, seed: 1}}\n")
    capped = dataset_of({"data": str(config)}, "tasks.t", tmp_path, None)
    config.write_text(config.read_text().replace("max_length: 16\n", ""))
    uncapped = dataset_of({"data": str(config)}, "tasks.t", tmp_path, None)
    assert (capped.max_length, uncapped.max_length) == (16, None)
    jobs = collect_job(capped, "train"), collect_job(uncapped, "train")
    assert jobs[0].args(None)[-1] == 16 and jobs[1].args(None)[-1] is None
    assert jobs[0].settings != jobs[1].settings
    assert "max_length" not in jobs[1].settings[-1]  # no cap: the settings as before it


def test_an_experiment_plans_the_ppo_demonstrations_before_the_agent_is_trained(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no runs/experts/ppo/maze_i/last.zip here
    main(["experiment", "--config", str(ROOT / "configs/experiments/oracle_ceiling.yaml"),
          "--config", str(ROOT / "configs/experiments/scales/learn.yaml"),
          "--only_tasks", '["Maze I (PPO demos)"]', "--dry_run", "true"])
    assert "to run   collect maze_i_ppo/train" in capsys.readouterr().out
