"""MV-MWM's multi-view masked autoencoder: the patches, the view-masking, the loss on the
hidden patches only against hand computations, an encoder that never sees a hidden patch,
the two-view batches of the stores, and the frozen or fine-tuned encoder of the RSSM."""

import numpy as np
import pytest
import torch

from arp_lightning.data.multiview import MultiViewFrames
from arp_lightning.losses import masked_patch_loss
from arp_lightning.models.mvmae import (
    MAEFrameEncoder,
    MultiViewMAE,
    patchify,
    unpatchify,
    view_masking,
)
from arp_lightning.models.mvmae_pretrain import MVMAEPretraining, reconstruction_grid
from arp_lightning.store import StoreError
from tests.store_fixtures import FRAME_SHAPE, write_store

TINY = {"image_size": 16, "patch_size": 8, "dim": 16, "depth": 1, "heads": 2,
        "decoder_dim": 8, "decoder_depth": 1, "decoder_heads": 2}


def tiny_frames(b=3, seed=0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (b, 2, 16, 16, 3), generator=g, dtype=torch.uint8)


def test_patches_are_row_major_on_the_pixel_scale_and_unpatchify_inverts_them():
    frame = torch.zeros(16, 16, 3, dtype=torch.uint8)
    frame[:8, 8:] = 255  # the top-right patch
    patches = patchify(frame, 8)
    assert patches.shape == (4, 8 * 8 * 3)
    assert torch.all(patches[1] == 0.5) and torch.all(patches[[0, 2, 3]] == -0.5)
    frames = tiny_frames()
    image = unpatchify(patchify(frames, 8), 8)
    assert torch.allclose(image, frames.movedim(-1, -3).float() / 255.0 - 0.5)


def test_view_masking_hides_one_whole_view_and_the_ratio_of_the_others_patches():
    masked = view_masking(200, 2, 16, 0.75, torch.Generator().manual_seed(0))
    whole = masked.all(-1)
    assert whole.sum(1).eq(1).all()  # exactly one view masked whole per sample
    assert 60 < int(whole[:, 0].sum()) < 140  # either camera, drawn evenly
    assert masked[~whole].sum(-1).eq(12).all()  # round(0.75 * 16) of the other view's
    again = view_masking(200, 2, 16, 0.75, torch.Generator().manual_seed(0))
    assert torch.equal(masked, again)
    only_views = view_masking(10, 2, 16, 0.0)
    assert only_views.sum((1, 2)).eq(16).all() and only_views.all(-1).sum(1).eq(1).all()
    for views, ratio in ((1, 0.5), (2, 1.0)):
        with pytest.raises(ValueError, match="view masking needs two views"):
            view_masking(1, views, 16, ratio)


def test_masked_patch_loss_is_the_mean_over_hidden_patches_of_their_pixel_mse():
    prediction = torch.tensor([[[[1.0, 1.0], [2.0, 0.0]], [[3.0, 1.0], [0.0, 4.0]]]])
    target = torch.zeros_like(prediction)  # [1 sample, 2 views, 2 patches, 2 pixels]
    masked = torch.tensor([[[False, True], [True, True]]])
    # hidden patches' pixel MSEs: (4 + 0) / 2, (9 + 1) / 2, (0 + 16) / 2; the visible one
    # (MSE 1) is left out
    assert masked_patch_loss(prediction, target, masked).item() == pytest.approx((2 + 5 + 8) / 3)


def test_the_encoder_sees_only_the_visible_patches():
    torch.manual_seed(0)
    mae = MultiViewMAE(**TINY)
    frames = tiny_frames(b=1)
    masked = torch.tensor([[[True, False, True, False], [True, True, True, True]]])
    prediction, target = mae(frames, masked)
    assert prediction.shape == target.shape == (1, 2, 4, 8 * 8 * 3)
    hidden = frames.clone()
    hidden[0, 0, :8, :8] = 0  # front patch 0 (masked)
    hidden[0, 0, 8:, :8] = 255  # front patch 2 (masked)
    hidden[0, 1] = 255 - hidden[0, 1]  # the whole wrist view (masked)
    assert torch.equal(mae(hidden, masked)[0], prediction)
    seen = frames.clone()
    seen[0, 0, :8, 8:] = 255 - seen[0, 0, :8, 8:]  # front patch 1 (visible)
    assert not torch.allclose(mae(seen, masked)[0], prediction)


def test_the_pretraining_loss_on_a_tiny_batch_matches_a_hand_computation():
    torch.manual_seed(0)
    module = MVMAEPretraining(**TINY, mask_ratio=0.5)
    frames = tiny_frames(b=4)
    masked = view_masking(4, 2, 4, 0.5, torch.Generator().manual_seed(3))
    loss, parts, prediction = module.loss(frames, masked)
    target = patchify(frames, 8)
    errors = {(b, v, p): float((prediction[b, v, p] - target[b, v, p]).pow(2).mean())
              for b in range(4) for v in range(2) for p in range(4) if masked[b, v, p]}
    assert len(errors) == 4 * (4 + 2)  # a whole view and half of the other per sample
    assert loss.item() == pytest.approx(np.mean(list(errors.values())), rel=1e-5)
    for v, name in enumerate(("front", "wrist")):
        whole = [e for (b, view, _), e in errors.items() if view == v and masked[b, v].all()]
        assert parts[f"{name}_from_others"].item() == pytest.approx(np.mean(whole), rel=1e-5)
    partial = [e for (b, v, _), e in errors.items() if not masked[b, v].all()]
    assert parts["masked_patches"].item() == pytest.approx(np.mean(partial), rel=1e-5)
    grid = reconstruction_grid(frames, masked, prediction.detach(), 8)
    assert grid.shape[0] == 3 and 0.0 <= grid.min() and grid.max() <= 1.0
    with pytest.raises(ValueError, match="mask_ratio in \\[0, 1\\)"):
        MVMAEPretraining(**TINY, mask_ratio=1.0)


def test_two_view_batches_hold_the_front_frames_then_the_wrist_ones(tmp_path):
    episodes = write_store(tmp_path / "two.h5", views=("wrist",))
    dataset = MultiViewFrames(tmp_path / "two.h5", ("front", "wrist"))
    assert len(dataset) == sum(len(ep["actions"]) for ep in episodes)
    batch = dataset.__getitems__([6, 0])["frames"]  # step 1 of episode 1, step 0 of episode 0
    assert batch.shape == (2, 2, *FRAME_SHAPE)
    np.testing.assert_array_equal(batch[0, 0].numpy(), episodes[1]["frames"][1])
    np.testing.assert_array_equal(batch[0, 1].numpy(), 255 - episodes[1]["frames"][1])
    np.testing.assert_array_equal(batch[1, 0].numpy(), episodes[0]["frames"][0])
    write_store(tmp_path / "one.h5")
    with pytest.raises(StoreError, match="no view 'wrist'"):
        MultiViewFrames(tmp_path / "one.h5", ("front", "wrist"))
    with pytest.raises(StoreError, match="must start with 'front'"):
        MultiViewFrames(tmp_path / "two.h5", ("wrist", "front"))


@pytest.mark.parametrize("finetune", [False, True])
def test_the_world_models_encoder_reads_every_front_patch_frozen_or_finetuned(finetune):
    torch.manual_seed(0)
    mae = MultiViewMAE(**TINY)
    encoder = MAEFrameEncoder(mae, frame_stack=2, token_dim=3, finetune=finetune)
    stacked = tiny_frames(b=3)  # [N, S = 2, H, W, 3]
    out = encoder(stacked)
    assert out.shape == (3, 2 * 4 * 3) == (3, encoder.out_dim)
    expected = encoder.project(mae.embed(stacked.flatten(0, 1))).reshape(3, -1)
    assert torch.allclose(out, expected)
    out.sum().backward()
    assert encoder.project.weight.grad is not None
    reading = [p for name, p in mae.named_parameters()
               if not name.startswith(("decoder", "mask_token", "head"))]
    assert len(reading) > 4 and all((p.grad is not None) == finetune for p in reading)
