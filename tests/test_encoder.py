import numpy as np
import pytest
import torch

from arp_lightning.encoder import Encoder, EncoderError, build_encoder


@pytest.fixture(scope="module")
def encoder():
    return build_encoder({"name": "mini_clip", "checkpoint": None, "batch_size": 4})


def frames(n, size=64, seed=0):
    return torch.from_numpy(np.random.default_rng(seed).integers(0, 256, (n, size, size, 3),
                                                                  dtype=np.uint8))


def test_mini_clip_random_weights_give_float32_embeddings(encoder):
    assert isinstance(encoder, Encoder)
    img = encoder.encode_images(frames(6))
    txt = encoder.encode_text(["the mouse is next to the yellow cheese", "a red gem"])
    assert img.shape == (6, encoder.embed_dim) and img.dtype == torch.float32
    assert txt.shape == (2, encoder.embed_dim) and txt.dtype == torch.float32
    assert encoder.image_size == (64, 64)


def test_batching_does_not_change_embeddings(encoder):
    f = frames(9)
    whole = torch.cat([encoder.forward_pixels(encoder.preprocess(f[i : i + 1])) for i in range(9)])
    assert torch.allclose(encoder.encode_images(f), whole, atol=1e-5)
    assert torch.allclose(encoder.encode_images(f.numpy()), whole, atol=1e-5)


def test_preprocessing_resizes_and_normalizes(encoder):
    x = encoder.preprocess(frames(2, size=32))
    assert x.shape == (2, 3, 64, 64) and x.dtype == torch.float32
    white = encoder.preprocess(torch.full((1, 100, 80, 3), 255, dtype=torch.uint8))
    expected = (1 - torch.tensor(encoder.mean)) / torch.tensor(encoder.std)
    assert white.shape == (1, 3, 64, 64)
    assert torch.allclose(white[0, :, 10, 10], expected, atol=1e-4)


def test_multiscale_features_end_with_the_embeddings(encoder):
    f = frames(3)
    img = encoder.multiscale_image_features(f)
    depth = len(encoder.model.visual.transformer.resblocks)
    assert img.blocks.shape == (3, depth, encoder.model.visual.transformer.width)
    assert torch.allclose(img.final, encoder.encode_images(f), atol=1e-5)
    assert img.flat().shape == (3, img.blocks[0].numel() + encoder.embed_dim)
    texts = ["a blue key", "the mouse is far from the red diagonal line"]
    txt = encoder.multiscale_text_features(texts)
    assert txt.blocks.shape[:2] == (2, len(encoder.model.transformer.resblocks))
    assert torch.allclose(txt.final, encoder.encode_text(texts), atol=1e-5)


def test_fingerprint_tracks_weights_and_preprocessing(encoder):
    same = build_encoder({"name": "mini_clip", "checkpoint": None})
    other_seed = build_encoder({"name": "mini_clip", "checkpoint": None, "seed": 1})
    half = build_encoder({"name": "mini_clip", "checkpoint": None, "precision": "bfloat16"})
    assert encoder.fingerprint == same.fingerprint
    assert len({encoder.fingerprint, other_seed.fingerprint, half.fingerprint}) == 3
    assert half.encode_images(frames(2)).dtype == torch.float32


@pytest.mark.parametrize(
    "bad, message",
    [
        (torch.zeros(2, 3, 64, 64, dtype=torch.uint8), "channels-first"),
        (torch.zeros(64, 64, 3, dtype=torch.uint8), "add a batch dimension"),
        (torch.zeros(2, 64, 64, 3), "uint8"),
        (torch.zeros(2, 64, 64, 1, dtype=torch.uint8), r"\[B, H, W, 3\]"),
        (torch.zeros(2, 1, 64, 3, dtype=torch.uint8), "cannot be resized"),
        ([[1, 2, 3]], "tensor or array"),
    ],
)
def test_frames_the_encoder_cannot_take_fail_clearly(encoder, bad, message):
    with pytest.raises(EncoderError, match=message):
        encoder.encode_images(bad)


def test_bad_texts_and_settings_fail_clearly(encoder):
    with pytest.raises(EncoderError, match="list of strings"):
        encoder.encode_text("not a list")
    with pytest.raises(EncoderError, match="precision"):
        build_encoder({"name": "mini_clip", "checkpoint": None, "precision": "float8"})


def test_missing_mini_clip_checkpoint_names_the_way_to_build_it(tmp_path):
    with pytest.raises(EncoderError, match="arp fit --config configs/pretrain/mini_clip.yaml"):
        build_encoder({"name": "mini_clip", "checkpoint": str(tmp_path / "none.pt")})
