"""What the multi-view masked autoencoder costs on a CPU (issue 23, item 2):

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_mvmae.py [--steps 20]

1. its pretraining: optimizer steps per second of the model of configs/tasks/pickup_cup/mvmae.yaml
   on batches of 64 two-view samples (in memory, so the figure is the model's);
2. ARP-RSSM's training step on the windows of configs/methods/arp_rssm.yaml (16 windows
   of 8 steps) with the conv encoder, the frozen autoencoder (mvmae_encoder.yaml) and the
   fine-tuned one;
3. the colour jitter of the RSSM configs on one 8-frame window (the data path's added cost).

Each figure is per second of wall time and per second of this process's CPU time (what a
shared machine's load moves least), after 2 warm-up steps. Frames are random: the cost does
not depend on what they show.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch
import yaml

from arp_lightning.data.datamodule import Augmentation
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.models.mvmae_pretrain import MVMAEPretraining

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def init_args(name: str, section: str = "model") -> dict:
    return yaml.safe_load((CONFIGS / name).read_text())[section]["init_args"]


def rate(step: Callable[[], None], steps: int) -> tuple[float, float]:
    """Steps per second of wall time and of this process's CPU time."""
    for _ in range(2):
        step()
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def training_step(model: torch.nn.Module, loss: Callable[[], torch.Tensor]) -> Callable[[], None]:
    optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-4)

    def step() -> None:
        optimizer.zero_grad()
        loss().backward()
        optimizer.step()
    return step


def rssm_batch(g: torch.Generator, b: int = 16, k: int = 8) -> dict[str, torch.Tensor]:
    actions = torch.rand(b, k, 4, generator=g)
    return {"frames": torch.randint(0, 256, (b, k, 1, 64, 64, 3), generator=g, dtype=torch.uint8),
            "returns": torch.rand(b, k, generator=g), "actions": actions,
            "target_actions": actions, "mask": torch.ones(b, k, dtype=torch.bool)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20)
    steps = parser.parse_args().steps
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)

    mae = MVMAEPretraining(**init_args("tasks/pickup_cup/mvmae.yaml"))
    frames = torch.randint(0, 256, (64, 2, 64, 64, 3), generator=g, dtype=torch.uint8)
    wall, cpu = rate(training_step(mae, lambda: mae.loss(frames, mae.masks(64))[0]), steps)
    print(f"MV-MAE pretraining ({sum(p.numel() for p in mae.parameters()) / 1e6:.2f}M "
          f"parameters, batch 64): {wall:.2f} steps/s wall, {cpu:.2f} per CPU s")

    with tempfile.TemporaryDirectory() as folder:
        checkpoint = Path(folder) / "mvmae.ckpt"
        torch.save({"state_dict": mae.state_dict(), "hyper_parameters": dict(mae.hparams)},
                   checkpoint)
        overlay = init_args("tasks/pickup_cup/mvmae_encoder.yaml")["vision"]
        encoders = {"conv": {}, "mvmae frozen": {**overlay, "mvmae_checkpoint": str(checkpoint)},
                    "mvmae fine-tuned": {**overlay, "mvmae_checkpoint": str(checkpoint),
                                         "mvmae_finetune": True}}
        batch = rssm_batch(g)
        arp = init_args("methods/arp_rssm.yaml")
        for name, extra in encoders.items():
            model = ARPRSSM(**{**arp, "vision": {**arp["vision"], **extra}})
            wall, cpu = rate(training_step(model, lambda m=model: m.loss(batch)[0]), steps)
            print(f"ARP-RSSM, {name} encoder (16 windows of 8): {wall:.2f} steps/s wall, "
                  f"{cpu:.2f} per CPU s")

    jitter = Augmentation(**init_args("methods/arp_rssm.yaml", "data")["augment"])
    window = batch["frames"][0, :, 0]
    wall, cpu = rate(lambda: jitter(window), 10 * steps)
    print(f"colour jitter of one 8-frame window: {1e3 / wall:.1f} ms wall, {1e3 / cpu:.1f} ms "
          f"CPU")


if __name__ == "__main__":
    main()
