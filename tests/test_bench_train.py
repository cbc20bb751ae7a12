"""bench/bench_train.py's ARP-RSSM setup: the Pick Up Cup config's model on its windows."""

from pathlib import Path

import torch
import yaml

from arp_lightning.models.arp_rssm import ARPRSSM
from tests.bench_scripts import bench_script

ROOT = Path(__file__).resolve().parents[1]
bench_train = bench_script("bench_train")


def test_rssm_setup_trains_the_pickup_cup_model_on_its_windows(tmp_path):
    config = yaml.safe_load((ROOT / "configs/methods/arp_rssm.yaml").read_text())
    setup = bench_train.setup_of("arp_rssm", "frames")
    store = bench_train.synthetic_store(tmp_path / "s.h5", setup, episodes=20)
    dm = bench_train.datamodule(store, setup, workers=0)
    batch = next(iter(dm.train_dataloader()))
    assert batch["frames"].shape == (16, 8, 1, 64, 64, 3)
    assert batch["actions"].dtype == torch.float32 and batch["actions"].shape == (16, 8, 4)
    assert batch["mask"].sum(1).max() == 4  # whole 4-step episodes, right-aligned
    policy = bench_train.model(setup)
    assert isinstance(policy, ARPRSSM)
    for key, value in config["model"]["init_args"].items():  # a group: the fields it sets
        saved = policy.hparams[key]
        assert ({k: saved[k] for k in value} if isinstance(value, dict) else saved) == value
    assert policy.hparams.context_length == config["data"]["init_args"]["context_length"]
    per_wall_s, per_cpu_s = bench_train.train_steps(policy, bench_train.in_memory_batches(dm, 1), 1)
    assert per_wall_s > 0 and per_cpu_s > 0
