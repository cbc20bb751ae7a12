"""Every method config trains a few steps on the same backbone and data."""

from pathlib import Path

import lightning.pytorch as pl
import pytest
import torch
import yaml

from arp_lightning.data.datamodule import TrajectoryDataModule
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from tests.tiny_store import write_tiny_store

CONFIGS = Path(__file__).parent.parent / "configs" / "methods"
TINY_CNN = {"name": "impala_cnn", "channels": [4], "out_dim": 8, "pooled_size": 2}
RANDOM_MINI_CLIP = {"name": "mini_clip", "checkpoint": None}
EXPECTED = {
    "arp_dt": ("return", False, True),
    "instructrl": ("text", False, False),
    "bc": ("none", False, False),
    "gc_instructrl": ("text", True, False),
    "gc_dt": ("return", False, True),
}


def method_config(method: str) -> tuple[dict, dict]:
    config = yaml.safe_load((CONFIGS / f"{method}.yaml").read_text())
    return config["model"]["init_args"], config["data"]["init_args"]


@pytest.mark.parametrize("method", sorted(EXPECTED))
def test_method_trains_a_few_steps(method, tmp_path):
    model_args, data_args = method_config(method)
    conditioning, goal, return_head = EXPECTED[method]
    assert model_args["conditioning"] == conditioning
    assert data_args.get("goal", False) == goal
    store = str(write_tiny_store(tmp_path / "train.h5", label=data_args["label"]))
    linked = {"goal_conditioned": goal, "context_length": data_args["context_length"],
              "frame_stack": data_args["frame_stack"]}  # what `arp fit` takes from the data
    model_args = {**model_args, **linked, "obs_encoder": TINY_CNN,
                  "transformer": {**model_args["transformer"], "width": 16, "heads": 2}}
    if "text_encoder" in model_args:  # the task's instruction, as the experiments set it
        model_args.update(text_encoder=RANDOM_MINI_CLIP, instruction="Collect the cheese.")
    torch.manual_seed(0)
    model = ARPDecisionTransformer(**model_args)
    assert (model.return_head is not None) == return_head
    data_args = {**data_args, "train": store, "val": store, "features": None,
                 "batch_size": 4, "num_workers": 0}
    before = [p.detach().clone() for p in model.parameters() if p.requires_grad]
    trainer = pl.Trainer(fast_dev_run=3, logger=False, enable_progress_bar=False,
                         enable_model_summary=False, default_root_dir=tmp_path)
    trainer.fit(model, datamodule=TrajectoryDataModule(**data_args))
    after = [p for p in model.parameters() if p.requires_grad]
    assert any(not torch.equal(a, b) for a, b in zip(after, before, strict=True))
    assert torch.isfinite(trainer.callback_metrics["train/loss"])


def test_text_conditioning_uses_the_instruction_embedding():
    model = ARPDecisionTransformer(
        obs_encoder=TINY_CNN, transformer={"width": 16, "heads": 2}, conditioning="text",
        instruction="collect the cheese", text_encoder=RANDOM_MINI_CLIP,
        return_loss={"weight": 0.0},
    )
    from arp_lightning.encoder import build_encoder

    expected = build_encoder(RANDOM_MINI_CLIP).encode_text(["collect the cheese"])[0]
    assert torch.allclose(model.instruction_embedding, expected)
    with pytest.raises(ValueError, match="model.text_encoder"):
        ARPDecisionTransformer(obs_encoder=TINY_CNN, conditioning="text")
