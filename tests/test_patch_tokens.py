"""The spatial observation pathway: the frozen encoder's patch tokens, cached or on the fly."""

import json
from unittest.mock import Mock

import numpy as np
import pytest
import torch

from arp_lightning.data.datamodule import TrajectoryWindows
from arp_lightning.encoder import EncoderError, build_encoder, patch_key
from arp_lightning.evaluation.rollout import OnlineReturn, rollout
from arp_lightning.models.adapter_finetuner import AdaptedEncoder
from arp_lightning.models.arp_dt import ARPDecisionTransformer
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning.stages.label import label
from arp_lightning.stages.label_caches import Caches
from arp_lightning.store import StoreError, TrajectoryStore
from tests.tiny_store import write_tiny_store

RANDOM_MINI_CLIP = {"name": "mini_clip", "checkpoint": None}
POLICY = {"name": "frozen_patch_tokens", "encoder": RANDOM_MINI_CLIP, "channels": 4,
          "out_dim": 8}


def frames(n=5, seed=0):
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.integers(0, 256, (n, 64, 64, 3), np.uint8))


def tiny_policy(**kwargs) -> ARPDecisionTransformer:
    torch.manual_seed(0)
    settings = dict(obs_encoder=POLICY, transformer={"width": 16, "heads": 2, "dropout": 0.0},
                    sample_actions=False)
    return ARPDecisionTransformer(**{**settings, **kwargs}).eval()


def test_the_reward_pass_gives_the_patch_tokens_of_its_tower():
    encoder = build_encoder(RANDOM_MINI_CLIP)
    x = frames()
    out = encoder.encode_images_with_bases(x, patches=True)
    assert list(out) == [encoder.fingerprint, patch_key(encoder.fingerprint)]
    tokens = out[patch_key(encoder.fingerprint)]
    assert tokens.shape == (5, 8, 8, 128)  # 64 px frames in 8 px patches, width 128
    assert torch.allclose(out[encoder.fingerprint], encoder.encode_images(x), atol=1e-5)
    assert torch.allclose(tokens, encoder.encode_patch_tokens(x), atol=1e-5)
    # a token describes its own patch: changing one corner patch moves its token most
    changed = x.clone()
    changed[:, :8, :8] = 255 - changed[:, :8, :8]
    delta = (encoder.encode_patch_tokens(changed) - tokens).norm(dim=-1).mean(0)
    assert delta[0, 0] == delta.max()
    # adapters leave the tokens alone: the adapted encoder gives its base's
    adapted = AdaptedEncoder(RANDOM_MINI_CLIP, hidden=16)
    both = adapted.encode_images_with_bases(x, patches=True)
    assert set(both) == {adapted.fingerprint, adapted.base.fingerprint,
                         patch_key(adapted.base.fingerprint)}
    assert torch.allclose(both[patch_key(adapted.base.fingerprint)], tokens, atol=1e-5)


def test_label_caches_the_tokens_the_policy_computes_on_the_fly(tmp_path):
    store = write_tiny_store(tmp_path / "train.h5", size=64)
    caches = Caches(features="mini_clip", patch_tokens="mini_clip_patches")
    label(stores=[str(store)], name="arp", encoder=RANDOM_MINI_CLIP, caches=caches)
    opened = TrajectoryStore(store)
    attrs = opened.features_attrs("mini_clip_patches")
    assert attrs["kind"] == "patches" and opened.features_attrs("mini_clip")["kind"] == "embedding"
    cached = opened.read("features/mini_clip_patches")
    assert cached.dtype == np.float16 and cached.shape == (opened.num_steps, 8, 8, 128)
    policy = tiny_policy()
    all_frames = torch.from_numpy(opened.read("frames"))
    on_the_fly = policy.obs_encoder.frame_inputs(all_frames)
    assert torch.allclose(torch.from_numpy(cached).float(), on_the_fly, rtol=1e-2, atol=1e-2)
    # a training batch from the cache plays as the same batch computed from frames
    from_cache = TrajectoryWindows(store, "arp", "mini_clip_patches").__getitems__([3, 9, 14])
    from_frames = TrajectoryWindows(store, "arp").__getitems__([3, 9, 14])
    with torch.no_grad():
        a = policy.forward_batch(from_cache)["action_logits"]
        b = policy.forward_batch(from_frames)["action_logits"]
    assert torch.allclose(a, b, atol=1e-2)
    opened.close()
    label(stores=[str(store)], name="arp", encoder=RANDOM_MINI_CLIP,
          caches=caches)  # up to date: nothing rewritten
    assert TrajectoryStore(store).features_attrs("mini_clip_patches") == attrs


def test_patch_token_policy_shapes_and_causality():
    policy = tiny_policy()
    b, k = 2, 4
    tokens = torch.randn(b, k, 1, 8, 8, 128, generator=torch.Generator().manual_seed(0))
    args = dict(returns=torch.rand(b, k), actions=torch.randint(0, 15, (b, k)),
                timesteps=torch.arange(k).repeat(b, 1), mask=torch.ones(b, k, dtype=torch.bool))
    with torch.no_grad():
        out = policy(tokens, **args)
        later = tokens.clone()
        later[:, 2:] = torch.randn_like(later[:, 2:])
        changed = policy(later, **args)
    assert out["action_logits"].shape == (b, k, 15) and out["hidden"].shape == (b, k, 16)
    assert torch.equal(out["action_logits"][:, :2], changed["action_logits"][:, :2])
    assert not torch.allclose(out["action_logits"][:, 2:], changed["action_logits"][:, 2:])
    with pytest.raises(ValueError, match=r"frozen_patch_tokens expects \[N, 1, 8, 8, 128\] "
                                         r"patch tokens, got \[8, 1, 128\].*--caches.patch_tokens"):
        policy(torch.randn(b, k, 1, 128), **args)


def test_the_rollout_reads_the_policy_tokens_from_the_reward_pass(monkeypatch):
    policy = tiny_policy()
    label_attrs = {"encoder": json.dumps(RANDOM_MINI_CLIP), "reward_offset": 0.0,
                   "return_scale": 100.0}
    reward_model = RewardModel(AdaptedEncoder(RANDOM_MINI_CLIP, hidden=16),
                               build_reward({"name": "cosine", "scale": 100.0}),
                               "collect the yellow cheese")
    kwargs = dict(online=OnlineReturn(reward_model, label_attrs, 1.0), record=2,
                  env_kwargs={"max_episode_steps": 8})
    levels = [100003, 100004]
    own_pass = Mock(wraps=policy.obs_encoder.encoder.encode_patch_tokens)
    monkeypatch.setattr(policy.obs_encoder.encoder, "encode_patch_tokens", own_pass)
    shared = rollout(policy, "arp/MazeI-test-v0", levels, **kwargs)
    assert not own_pass.called  # one vision pass per step served reward and policy
    # the two-pass path: the policy encodes its frames itself
    monkeypatch.setattr("arp_lightning.evaluation.rollout._shared_input_key", lambda p: None)
    separate = rollout(policy, "arp/MazeI-test-v0", levels, **kwargs)
    # at most one pass per step, each distinct frame through it once (FrameMemo)
    assert 0 < own_pass.call_count <= max(r.length for r in separate)
    encoded = sum(len(call.args[0]) for call in own_pass.call_args_list)
    assert encoded == len({f.tobytes() for r in separate for f in r.frames[:r.length]})
    for a, b in zip(shared, separate, strict=True):
        assert (a.level, a.success, a.length) == (b.level, b.success, b.length)
        assert a.rewards == b.rewards and a.returns == b.returns


def test_an_encoder_without_a_patch_grid_is_one_clear_error():
    encoder = build_encoder(RANDOM_MINI_CLIP)
    features = encoder.multiscale_pixels(encoder.preprocess(frames(1)))
    without = type(features)(features.blocks, features.final)
    with pytest.raises(EncoderError, match="gives no patch tokens"):
        encoder.patches_of(without)


def test_label_refuses_one_name_for_two_caches(tmp_path):
    store = write_tiny_store(tmp_path / "train.h5", size=64)
    with pytest.raises(ValueError, match="caches.patch_tokens: 'x' is also the features name"):
        label(stores=[str(store)], encoder=RANDOM_MINI_CLIP,
              caches=Caches(features="x", patch_tokens="x"))


JITTER = {"brightness": 0.3, "contrast": 0.3, "saturation": 0.3, "hue": 0.05, "degrees": 5.0}
AUGMENTED = Caches(patch_tokens="mini_clip_patches", augment_patch_tokens=JITTER, augment_copies=3)


def test_label_caches_augmented_copies_that_training_windows_draw_from(tmp_path):
    from arp_lightning.data.datamodule import Augmentation
    from arp_lightning.stages.label_caches import augmentation_generator

    store = write_tiny_store(tmp_path / "train.h5", size=64)
    val = write_tiny_store(tmp_path / "val.h5", size=64, seed=1)
    label(stores=[str(store), str(val)], name="arp", encoder=RANDOM_MINI_CLIP, caches=AUGMENTED)
    opened = TrajectoryStore(store)
    copies = opened.read("features/mini_clip_patches_augmented")
    plain = opened.read("features/mini_clip_patches")
    assert copies.shape == (opened.num_steps, 3, 8, 8, 128) and copies.dtype == np.float16
    assert TrajectoryStore(val).features_attrs("mini_clip_patches_augmented") is None
    # copy k of episode e: the encoder's tokens of e's frames under one draw of the jitter
    episode, copy = 1, 2
    steps = opened.episode_slice(episode)
    augmented = Augmentation(**JITTER)(torch.from_numpy(opened.read("frames", episode)),
                                       augmentation_generator(episode, copy, 3))
    expected = build_encoder(RANDOM_MINI_CLIP).encode_patch_tokens(augmented)
    assert torch.allclose(torch.from_numpy(copies[steps, copy]).float(), expected, atol=1e-2)
    assert not np.allclose(copies[steps, copy], plain[steps], atol=1e-2)
    # training windows read one copy per window; validation windows the plain tokens
    torch.manual_seed(0)
    windows = TrajectoryWindows(store, "arp", "mini_clip_patches",
                                augment=Augmentation(**JITTER))
    batch = windows.__getitems__(list(range(opened.num_steps)))["features"][:, -1, 0]
    last = torch.from_numpy(copies).float()
    picked = [next(k for k in range(3) if torch.equal(batch[i], last[i, k]))
              for i in range(opened.num_steps)]
    assert set(picked) == {0, 1, 2}  # each window draws its copy
    plain_batch = TrajectoryWindows(val, "arp", "mini_clip_patches").__getitems__([5])
    assert plain_batch["features"].shape[-3:] == (8, 8, 128)
    # up to date: not drawn again; another augmentation than the cache's: one clear line
    before = opened.features_attrs("mini_clip_patches_augmented")
    opened.close()
    label(stores=[str(store), str(val)], name="arp", encoder=RANDOM_MINI_CLIP, caches=AUGMENTED)
    assert TrajectoryStore(store).features_attrs("mini_clip_patches_augmented") == before
    with pytest.raises(StoreError, match=r"train.h5: features 'mini_clip_patches_augmented' "
                                         r"were drawn with augment .*not data.augment's"):
        TrajectoryWindows(store, "arp", "mini_clip_patches",
                          augment=Augmentation(**{**JITTER, "degrees": 0.0}))
    with pytest.raises(StoreError, match=r"val.h5: no cached features "
                                         r"'mini_clip_patches_augmented'.*caches.augment_patch_tokens"):
        TrajectoryWindows(val, "arp", "mini_clip_patches", augment=Augmentation(**JITTER))


def test_augmented_copies_need_their_patch_tokens(tmp_path):
    store = write_tiny_store(tmp_path / "train.h5", size=64)
    with pytest.raises(ValueError,
                       match="caches.augment_patch_tokens: give caches.patch_tokens too"):
        label(stores=[str(store)], encoder=RANDOM_MINI_CLIP,
              caches=Caches(augment_patch_tokens=JITTER))
    with pytest.raises(ValueError, match="caches.augment_patch_tokens: .*unexpected keyword"):
        label(stores=[str(store)], encoder=RANDOM_MINI_CLIP,
              caches=Caches(patch_tokens="p", augment_patch_tokens={"blur": 1.0}))
