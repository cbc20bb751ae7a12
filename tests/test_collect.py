"""`arp collect`: expert stores per split that replay to the same frames."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest

from arp_lightning.cli import main
from arp_lightning.registry import EXPERTS
from arp_lightning.stages.collect import CollectedStore, Split, collect, expert_record
from arp_lightning.store import TrajectoryStore

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "tasks"


def _replay(store: TrajectoryStore, episode: int) -> np.ndarray:
    env = gymnasium.make(store.env_id)
    ep = store.episode(episode)
    frames = [env.reset(options={"level": ep.level_seed})[0]]
    frames += [env.step(int(a))[0] for a in ep.actions]
    return np.stack(frames)


def test_collect_writes_valid_stores_that_replay(tmp_path):
    collect(
        env="arp/MazeIII-test-v0", expert="maze_bfs", out_dir=str(tmp_path),
        splits={"train": Split(episodes=6, seed=0),
                "val": Split(episodes=3, seed=1, start_level=500, num_levels=100),
                "test": Split(episodes=2, seed=2, env="arp/MazeI-test-v0")},
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["test.h5", "train.h5", "val.h5"]
    train = TrajectoryStore(tmp_path / "train.h5")
    assert train.num_episodes == 6 and train.success.all()
    assert train.env_id == "arp/MazeIII-test-v0" and train.frame_shape == (64, 64, 3)
    assert train.instruction == "Navigate a maze to collect the red diagonal line."
    assert train.action_space == gymnasium.spaces.Discrete(15)
    for e in range(train.num_episodes):
        ep = train.episode(e)
        assert ep.env_rewards[-1] == 10.0 and ep.terminated[-1]
        np.testing.assert_array_equal(_replay(train, e), np.concatenate(
            [ep.frames, ep.final_frame[None]]))
    val = TrajectoryStore(tmp_path / "val.h5")
    assert all(500 <= s < 600 for s in val.level_seeds)
    test = TrajectoryStore(tmp_path / "test.h5")
    assert test.env_id == "arp/MazeI-test-v0" and min(test.level_seeds) >= 100000


def test_collect_is_deterministic_per_seed(tmp_path):
    for name in ("a", "b"):
        collect(env="arp/MazeII-train-v0", expert="maze_bfs", out_dir=str(tmp_path / name),
                splits={"train": Split(episodes=4, seed=7)})
    a, b = (TrajectoryStore(tmp_path / n / "train.h5") for n in ("a", "b"))
    np.testing.assert_array_equal(a.level_seeds, b.level_seeds)
    np.testing.assert_array_equal(a.read("frames"), b.read("frames"))


def test_cli_collect_with_the_shipped_config_and_fewer_episodes(tmp_path, capsys):
    splits = ("{train: {episodes: 4, seed: 0}, val: {episodes: 2, seed: 1, start_level: 500, "
              "num_levels: 500}, test: {env: arp/MazeI-test-v0, episodes: 2, seed: 2}}")
    main(["collect", "--config", str(CONFIGS / "maze_i" / "data.yaml"), "--splits", splits,
          "--out_dir", str(tmp_path), "--env_kwargs", "{frame_size: 32}"])
    stores = {p.stem: TrajectoryStore(p) for p in tmp_path.glob("*.h5")}
    assert {k: s.num_episodes for k, s in stores.items()} == {"train": 4, "val": 2, "test": 2}
    assert stores["train"].frame_shape == (32, 32, 3)
    assert not list(tmp_path.glob("*.partial"))
    with pytest.raises(SystemExit, match="train.h5 exists; set overwrite: true"):
        main(["collect", "--config", str(CONFIGS / "maze_i" / "data.yaml"),
              "--out_dir", str(tmp_path)])


def test_collect_errors_name_the_field(tmp_path):
    with pytest.raises(ValueError, match="unknown env 'arp/Nope-v0'"):
        collect(env="arp/Nope-v0", expert="maze_bfs", out_dir=str(tmp_path),
                splits={"train": Split(episodes=1)})
    with pytest.raises(ValueError, match="splits.train.episodes must be at least 1"):
        collect(env="arp/MazeI-train-v0", expert="maze_bfs", out_dir=str(tmp_path),
                splits={"train": Split(episodes=0)})
    assert not list(tmp_path.iterdir())


def test_collect_records_its_settings_and_a_rerun_keeps_finished_stores(tmp_path, capsys):
    settings = dict(env="arp/MazeI-train-v0", expert="maze_bfs", out_dir=str(tmp_path),
                    splits={"train": Split(episodes=1, seed=3)}, env_kwargs={"frame_size": 32})
    made = collect(**settings)
    store = TrajectoryStore(tmp_path / "train.h5")
    assert made == {"train": CollectedStore(tmp_path / "train.h5", store.instruction,
                                            store.provenance["fingerprint"])}
    assert store.env_kwargs == {"frame_size": 32}
    assert store.provenance["split"] == {"episodes": 1, "seed": 3, "env": "arp/MazeI-train-v0",
                                         "start_level": None, "num_levels": None}
    assert store.provenance["expert"] == "maze_bfs" and len(store.provenance["fingerprint"]) == 16
    assert store.provenance["intended_actions"] is False
    written = (tmp_path / "train.h5").stat().st_mtime_ns
    assert collect(**settings) == made  # a finished store is returned as it is
    assert "train.h5 up to date, skipped" in capsys.readouterr().out
    assert (tmp_path / "train.h5").stat().st_mtime_ns == written
    with pytest.raises(ValueError, match="exists; set overwrite: true .*other settings"):
        collect(**{**settings, "env_kwargs": {"frame_size": 48}})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["train.h5"]


def test_the_settings_say_whether_the_expert_records_intended_actions():
    """Recovery demos' stores are told apart by their intended actions."""
    assert expert_record(EXPERTS.build({"name": "pickup_cup_script",
                                        "perturbed_fraction": 0.5})) == {"intended_actions": True}
    assert expert_record(EXPERTS.build("pickup_cup_script")) == {"intended_actions": False}
    assert expert_record(EXPERTS.build("maze_bfs")) == {"intended_actions": False}
