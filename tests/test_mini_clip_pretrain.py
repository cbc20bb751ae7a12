import pytest
import torch
import yaml

from arp_lightning.cli import main
from arp_lightning.encoder import EncoderError, build_encoder
from arp_lightning.models.clip_pretrain import (
    DEFAULT_CONFIG,
    CaptionedScenesDataModule,
    ensure_mini_clip_checkpoint,
    image_to_text_retrieval,
)


def fast_args(tmp_path, export):
    return ["--trainer.fast_dev_run", "2", "--trainer.default_root_dir", str(tmp_path),
            "--data.init_args.batch_size", "8", "--data.init_args.val_size", "8",
            "--model.init_args.export_path", str(export)]


def test_pretraining_runs_and_exports_weights_the_encoder_loads(tmp_path):
    export = tmp_path / "mini_clip.pt"
    main(["fit", "--config", str(DEFAULT_CONFIG), *fast_args(tmp_path, export)])
    trained = build_encoder({"name": "mini_clip", "checkpoint": str(export)})
    random = build_encoder({"name": "mini_clip", "checkpoint": None})
    state = torch.load(export, weights_only=True)
    assert torch.equal(trained.model.visual.conv1.weight, state["visual.conv1.weight"])
    assert not torch.equal(trained.model.visual.conv1.weight, random.model.visual.conv1.weight)
    assert trained.fingerprint != random.fingerprint


def test_config_round_trips_through_print_config(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--config", str(DEFAULT_CONFIG), "--print_config"])
    printed = yaml.safe_load(capsys.readouterr().out)
    original = yaml.safe_load(DEFAULT_CONFIG.read_text())
    assert printed["model"] == original["model"]
    assert printed["data"]["init_args"].items() >= original["data"]["init_args"].items()
    assert printed["trainer"]["max_steps"] == original["trainer"]["max_steps"]
    again = tmp_path / "printed.yaml"
    again.write_text(yaml.safe_dump(printed))
    main(["fit", "--config", str(again), *fast_args(tmp_path, tmp_path / "again.pt")])
    assert (tmp_path / "again.pt").is_file()


def test_train_and_held_out_scenes_differ():
    data = CaptionedScenesDataModule(seed=0, train_size=4, val_size=4)
    assert not torch.equal(data.train_set[0][0], data.val_set[0][0])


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


def test_a_given_checkpoint_skips_pretraining(tmp_path):
    path = tmp_path / "given.pt"
    path.write_bytes(b"")
    assert ensure_mini_clip_checkpoint(path) == path
    with pytest.raises(EncoderError, match="not found"):
        ensure_mini_clip_checkpoint(tmp_path / "missing.pt")
