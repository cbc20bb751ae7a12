import json
import logging

import open_clip
import pytest
import torch

from arp_lightning.encoder import EncoderError, build_encoder
from arp_lightning_plugins.encoders.openclip import OpenClipEncoder

TINY = "ArpTest-TinyViT"


@pytest.fixture(scope="module", autouse=True)
def tiny_architecture(tmp_path_factory):
    path = tmp_path_factory.mktemp("configs") / f"{TINY}.json"
    path.write_text(json.dumps({
        "embed_dim": 16,
        "vision_cfg": {"image_size": 32, "layers": 2, "width": 32, "head_width": 16,
                       "patch_size": 8},
        "text_cfg": {"context_length": 16, "vocab_size": 49408, "width": 32, "heads": 2,
                     "layers": 2},
    }))
    open_clip.add_model_config(path)


def frames(n=3):
    return torch.randint(0, 256, (n, 48, 40, 3), dtype=torch.uint8,
                         generator=torch.Generator().manual_seed(0))


def test_any_open_clip_architecture_with_random_weights():
    enc = build_encoder({"name": "open_clip", "model": TINY, "pretrained": None})
    assert isinstance(enc, OpenClipEncoder)
    assert enc.image_size == (32, 32) and enc.embed_dim == 16
    assert enc.encode_images(frames()).shape == (3, 16)
    assert enc.encode_text(["a gem"]).shape == (1, 16)
    assert enc.multiscale_image_features(frames()).blocks.shape == (3, 2, 32)


def test_local_checkpoint_path_loads_the_same_weights(tmp_path, caplog):
    source = OpenClipEncoder(TINY, pretrained=None, seed=3)
    path = tmp_path / "tiny.pt"
    torch.save(source.model.state_dict(), path)
    caplog.clear()
    with caplog.at_level(logging.INFO):
        loaded = OpenClipEncoder(TINY, pretrained=str(path))
    lines = [r.getMessage() for r in caplog.records]
    assert f"encoder open_clip {TINY}: weights loaded from {path} (fingerprint " \
           f"{loaded.fingerprint})" in lines and not [x for x in lines if "random" in x]
    assert torch.equal(loaded.encode_images(frames()), source.encode_images(frames()))
    other = tmp_path / "other" / "tiny.pt"
    other.parent.mkdir()
    torch.save(OpenClipEncoder(TINY, pretrained=None, seed=4).model.state_dict(), other)
    assert OpenClipEncoder(TINY, pretrained=str(other)).fingerprint != loaded.fingerprint


def test_a_checkpoint_of_another_architecture_fails_clearly(tmp_path):
    path = tmp_path / "other.pt"
    torch.save({"visual.proj": torch.zeros(3, 3)}, path)
    with pytest.raises(EncoderError, match="is not an open_clip"):
        OpenClipEncoder(TINY, pretrained=str(path))


def test_missing_checkpoint_file_fails_clearly(tmp_path):
    with pytest.raises(EncoderError, match="not found"):
        OpenClipEncoder(TINY, pretrained=str(tmp_path / "missing.pt"))


def test_unknown_model_and_tag_fail_clearly():
    with pytest.raises(EncoderError, match="close matches: ViT-B-16"):
        OpenClipEncoder("ViT-B-61", pretrained=None)
    with pytest.raises(EncoderError, match="tags: openai"):
        OpenClipEncoder("ViT-B-16", pretrained="not-a-tag")


def test_uncached_weights_are_never_fetched_and_the_error_names_alternatives(monkeypatch, tmp_path):
    monkeypatch.setenv("HF_HOME", str(tmp_path))
    with pytest.raises(EncoderError, match="not cached.*local checkpoint path.*mini_clip"):
        OpenClipEncoder("ViT-B-16", pretrained="openai", cache_dir=str(tmp_path))
