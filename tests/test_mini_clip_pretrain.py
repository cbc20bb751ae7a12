import json
from pathlib import Path

import pytest
import torch
import yaml
from safetensors.torch import load_file

from arp_lightning.cli import main
from arp_lightning.data.captioned_scenes import CaptionedScenesDataModule
from arp_lightning.encoder import build_encoder
from arp_lightning.losses import agent_locating_loss
from arp_lightning.models.clip_pretrain import (
    MiniClipPretrain,
    export_open_clip_weights,
    image_to_text_retrieval,
    progress_probe,
)

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "pretrain" / "mini_clip.yaml"


def tiny_args(tmp_path, export, steps=2):
    callbacks = [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"dirpath": str(tmp_path / "checkpoints"),
                                "every_n_train_steps": 1, "save_last": True, "save_top_k": 0}}]
    return ["--trainer.max_steps", str(steps), "--trainer.val_check_interval", str(steps),
            "--trainer.default_root_dir", str(tmp_path),
            "--trainer.logger.init_args.save_dir", str(tmp_path),
            f"--trainer.callbacks={json.dumps(callbacks)}",
            "--data.init_args.batch_size", "8", "--data.init_args.val_size", "8",
            "--model.init_args.probe_groups", "4", "--model.init_args.export_path", str(export)]


def test_pretraining_exports_weights_the_encoder_loads_with_their_record(tmp_path):
    export = tmp_path / "mini_clip.safetensors"
    main(["fit", "--config", str(CONFIG), *tiny_args(tmp_path, export)])
    trained = build_encoder({"name": "mini_clip", "checkpoint": str(export)})
    random = build_encoder({"name": "mini_clip", "checkpoint": None})
    state = load_file(export)
    assert torch.equal(trained.model.visual.conv1.weight, state["visual.conv1.weight"])
    assert not torch.equal(trained.model.visual.conv1.weight, random.model.visual.conv1.weight)
    record = json.loads(export.with_suffix(".json").read_text())
    assert record["fingerprint"] == trained.fingerprint != random.fingerprint
    assert record["steps"] == 2 and record["bytes"] == export.stat().st_size
    assert {"val/R@1", "val/progress_spearman"} <= set(record["metrics"])


@pytest.mark.slow
def test_a_stopped_pretraining_resumes_from_its_last_checkpoint(tmp_path):
    main(["fit", "--config", str(CONFIG), *tiny_args(tmp_path, tmp_path / "a.safetensors", 2)])
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()
    main(["fit", "--config", str(CONFIG), *tiny_args(tmp_path, tmp_path / "b.safetensors", 3),
          "--ckpt_path", "last"])
    assert json.loads((tmp_path / "b.json").read_text())["steps"] == 3


def test_config_round_trips_through_print_config(capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--config", str(CONFIG), "--print_config"])
    printed = yaml.safe_load(capsys.readouterr().out)
    original = yaml.safe_load(CONFIG.read_text())
    assert printed["model"]["init_args"].items() >= original["model"]["init_args"].items()
    assert printed["data"]["init_args"].items() >= original["data"]["init_args"].items()
    assert printed["trainer"]["max_steps"] == original["trainer"]["max_steps"]


def test_batches_hold_whole_groups_and_held_out_scenes_differ():
    data = CaptionedScenesDataModule(seed=0, train_size=4, val_size=4, batch_size=8,
                                     group_size=4)
    batch = next(iter(data.train_dataloader()))
    assert batch.frames.shape == (8, 64, 64, 3) and len(batch.texts) == 8
    assert batch.agent_pixels.shape == (8, 2)
    assert batch.patch_labels.shape == batch.patch_things.shape == (8, 64)
    assert bool((batch.patch_labels >= 0).any()) and bool(batch.patch_things.any())
    assert not torch.equal(data.train_set[0][0][0], data.val_set[0][0][0])
    assert data.val_set[0][0].shape[0] == 1
    with pytest.raises(ValueError, match="data.batch_size: 6 is not a multiple of data.group_size"):
        CaptionedScenesDataModule(batch_size=6, group_size=4)


def test_the_progress_probe_pairs_groups_with_their_distances():
    probe = progress_probe(seed=2, groups=12, size=5)
    frames, texts, steps = probe.frames, probe.goal_texts, probe.steps
    assert frames.shape[1:] == (5, 64, 64, 3) and steps.shape == (len(texts), 5)
    assert len(probe.domains) == len(probe.captions) == len(texts)
    assert all(len(c) == 5 for c in probe.captions)
    for text, domain in zip(texts, probe.domains, strict=True):
        assert text.startswith("pick up the " if domain == "tabletop" else "collect the ")
    assert {"tabletop", "top-down"} <= set(probe.domains)
    assert bool((steps > 0).all()) and bool((steps.max(1).values > steps.min(1).values).all())


def test_the_locating_loss_is_the_cross_entropy_of_the_agents_patch():
    logits = torch.randn(3, 2, 4)
    pixels = torch.tensor([[0, 0], [63, 20], [-1, -1]])  # patches 0 and 1 * 4 + 1; none
    expected = torch.nn.functional.cross_entropy(logits[:2].reshape(2, 8), torch.tensor([0, 5]))
    assert torch.allclose(agent_locating_loss(logits, pixels, (64, 64)), expected)
    nothing = agent_locating_loss(logits, torch.full((3, 2), -1), (64, 64))
    assert nothing.item() == 0.0


def test_pretraining_with_the_locating_loss_trains_the_patch_tokens(tmp_path):
    start = tmp_path / "start.safetensors"
    export_open_clip_weights(build_encoder({"name": "mini_clip"}).model, start)
    export = tmp_path / "located.safetensors"
    overlay = CONFIG.with_name("mini_clip_tabletop.yaml")
    main(["fit", "--config", str(CONFIG), "--config", str(overlay),
          *tiny_args(tmp_path, export), "--model.init_args.init_weights", str(start)])
    record = json.loads(export.with_suffix(".json").read_text())
    assert {"train/locating_loss", "train/contrastive_loss", "val/group_R@1/top-down",
            "val/progress_spearman/tabletop"} <= set(record["metrics"])
    assert record["config"]["locate_weight"] == 1.0
    model_keys = set(build_encoder({"name": "mini_clip"}).model.state_dict())
    assert set(load_file(export)) == model_keys | {"agent_locator.weight", "agent_locator.bias"}
    data = CaptionedScenesDataModule(seed=0, train_size=40, batch_size=8, group_size=4)
    pixels = torch.cat([data.train_set[i].agent_pixels for i in range(40)])
    assert bool((pixels >= 0).all(1).any()) and int(pixels.max()) < 64


def test_image_to_text_retrieval_counts_a_caption_by_its_text():
    emb = torch.eye(4)
    texts = ["a", "b", "c", "d"]
    assert image_to_text_retrieval(emb, emb, texts, 1) == 1.0
    # caption i + 1 is nearest to image i, its own caption i comes second
    shifted = 0.6 * emb + 0.8 * emb.roll(1, 0)
    assert image_to_text_retrieval(emb, shifted, texts, 1) == 0.0
    assert image_to_text_retrieval(emb, shifted, texts, 2) == 1.0
    # image 1's nearest caption is the second copy of its own caption text: a hit
    assert image_to_text_retrieval(emb, emb[[0, 0, 2, 3]], ["a", "a", "c", "d"], 1) == 1.0


@pytest.mark.slow
def test_continued_pretraining_starts_from_exported_weights(tmp_path):
    export = tmp_path / "stage1.safetensors"
    main(["fit", "--config", str(CONFIG), *tiny_args(tmp_path, export)])
    model = MiniClipPretrain(init_weights=str(export))
    assert torch.equal(model.encoder.model.visual.conv1.weight,
                       load_file(export)["visual.conv1.weight"])
    continued = tmp_path / "continued"
    overlay = CONFIG.with_name("mini_clip_continue.yaml")
    main(["fit", "--config", str(CONFIG), "--config", str(overlay),
          *tiny_args(continued, continued / "stage2.safetensors"),
          "--model.init_args.init_weights", str(export)])
    record = json.loads((continued / "stage2.json").read_text())
    assert record["config"]["init_weights"] == str(export)
    with pytest.raises(FileNotFoundError, match="init_weights: .*missing.safetensors not found"):
        MiniClipPretrain(init_weights=str(tmp_path / "missing.safetensors"))
