"""Grounded patches, the agent-centred embedding and the adapters that read it (issue 21)."""

import math

import lightning.pytorch as pl
import pytest
import torch
import torch.nn.functional as F

from arp_lightning.data.finetune_data import FinetuneDataModule
from arp_lightning.encoder import EncoderError, build_encoder
from arp_lightning.grounding import (
    agent_centred_embedding,
    agent_centred_pool,
    agent_centred_weights,
    patch_embeddings,
)
from arp_lightning.losses import patch_grounding_loss
from arp_lightning.models.adapter_finetuner import AdapterFinetuner
from arp_lightning.models.clip_pretrain import patch_top_k
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning_plugins.encoders.mini_clip import AGENT_CENTRED
from tests.store_fixtures import write_store
from tests.tiny_clip import located_weights


@pytest.fixture(scope="module")
def located(tmp_path_factory):
    """Random mini-CLIP weights with a random agent-locating head, exported as v4 is."""
    return str(located_weights(tmp_path_factory.mktemp("located") / "located.safetensors"))


def test_the_grounding_loss_is_the_weighted_cross_entropy_of_each_patchs_text():
    e = F.normalize(torch.tensor([[[1.0, 0.0], [0.6, 0.8], [0.0, 1.0]]]), dim=-1)  # 3 patches
    t = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    labels = torch.tensor([[0, 1, -1]])  # the third patch shows nothing to learn
    weights = torch.tensor([[1.0, 0.2, 1.0]])
    scale = torch.tensor(10.0)

    def ce(logits, k):
        return -logits[k] + math.log(sum(math.exp(x) for x in logits))

    expected = (1.0 * ce([10.0, 0.0], 0) + 0.2 * ce([6.0, 8.0], 1)) / 1.2
    got = patch_grounding_loss(e, t, labels, weights, scale)
    assert got.item() == pytest.approx(expected, rel=1e-6)
    nothing = patch_grounding_loss(e, t, torch.full((1, 3), -1), weights, scale)
    assert nothing.item() == 0.0


def test_the_patch_probe_counts_a_patch_in_the_top_k_of_its_frame_for_its_text():
    e = torch.eye(4)[None]  # patch j's embedding is axis j
    t = torch.tensor([[1.0, 0.9, 0.8, 0.0]])  # patch 0 first, patch 2 third for this text
    labels, things = torch.zeros(1, 4, dtype=torch.long), torch.tensor([[True, False, True,
                                                                          False]])
    assert patch_top_k(e, t, labels, things, k=1).tolist() == [True, False]
    assert patch_top_k(e, t, labels, things, k=3).tolist() == [True, True]


def test_agent_centred_weights_are_a_gaussian_around_the_located_agent():
    logits = torch.full((1, 4, 4), -1e4)
    logits[0, 1, 2] = 0.0  # the head is sure: the agent is in patch (1, 2)
    w = agent_centred_weights(logits, width=1.0)[0]
    rows, cols = torch.meshgrid(torch.arange(4.0), torch.arange(4.0), indexing="ij")
    expected = torch.exp(-((rows - 1) ** 2 + (cols - 2) ** 2) / 2)
    assert torch.allclose(w, expected, atol=1e-6)


def test_the_agent_centred_embedding_rises_as_the_agent_nears_the_object():
    """A hand-built 8 x 8 frame: the object's patch (0, 7) embeds as the text, every other
    patch elsewhere; the agent walks toward it along the bottom row and up the right
    column. The global embedding (the mean of all patches) stays where it is."""
    torch.manual_seed(0)
    text = F.normalize(torch.randn(16), dim=0)
    patches = torch.randn(1, 8, 8, 16)
    patches -= (patches @ text)[..., None] * text  # orthogonal to the text
    patches[0, 0, 7] = text
    path = [(7, c) for c in range(8)] + [(r, 7) for r in range(6, 0, -1)]
    scores = []
    for r, c in path:
        logits = torch.full((1, 8, 8), -1e4)
        logits[0, r, c] = 0.0
        pooled = agent_centred_pool(patches, logits, width=2.0)
        scores.append(F.cosine_similarity(pooled, text[None]).item())
    assert all(b > a for a, b in zip(scores, scores[1:], strict=False))
    global_emb = F.normalize(patches, dim=-1).mean((1, 2))
    assert F.cosine_similarity(global_emb, text[None]).item() < scores[-1] / 2
    blend = agent_centred_embedding(global_emb, pooled, 0.25)
    assert torch.allclose(blend, 0.75 * F.normalize(global_emb) + 0.25 * F.normalize(pooled))


def test_weights_with_a_locating_head_give_grounded_patches_and_the_agent_centred_embedding(
        located):
    plain = build_encoder({"name": "mini_clip", "checkpoint": located, "agent_centred": None})
    centred = build_encoder({"name": "mini_clip", "checkpoint": located,
                             "agent_centred": {"width": 2, "weight": 0.5}})
    assert plain.agent_locator is not None and plain.fingerprint != centred.fingerprint
    frames = torch.randint(0, 256, (3, 64, 64, 3), dtype=torch.uint8)
    features = plain.multiscale_image_features(frames)
    assert features.patch_emb.shape == (3, 8, 8, 128) and features.agent_logits.shape == (3, 8, 8)
    with torch.no_grad():
        emb = patch_embeddings(plain.model.visual, features.patches)
        expected = agent_centred_embedding(
            features.final, agent_centred_pool(emb, features.agent_logits, 2.0), 0.5)
    assert torch.allclose(centred.encode_images(frames), expected, atol=1e-5)
    assert torch.allclose(plain.encode_images(frames), features.final, atol=1e-5)
    reward = build_reward({"name": "cosine", "scale": 100.0})
    a = RewardModel(plain, reward, "a mouse").rewards(frames)
    b = RewardModel(centred, reward, "a mouse").rewards(frames)
    assert not torch.allclose(a, b)


def test_auto_is_the_agent_centred_default_where_the_weights_can_locate_the_agent(located):
    auto = build_encoder({"name": "mini_clip", "checkpoint": located})
    assert auto.agent_centred == {k: float(v) for k, v in AGENT_CENTRED.items()}
    assert build_encoder({"name": "mini_clip", "checkpoint": None}).agent_centred is None
    assert build_encoder({"name": "mini_clip"}).agent_centred == auto.agent_centred  # v4


@pytest.mark.parametrize("settings, match", [
    ({"width": 2}, "expected {width: <patches>, weight: <0..1>}"),
    ("always", "expected {width: <patches>, weight: <0..1>}"),
    ("always", "expected {width: <patches>, weight: <0..1>}"),
    ({"width": 0, "weight": 0.5}, "width must be > 0"),
    ({"width": 2, "weight": 1.5}, "weight in \\[0, 1\\]"),
])
def test_bad_agent_centred_settings_are_one_line_errors(located, settings, match):
    with pytest.raises(EncoderError, match=f"encoder.agent_centred: .*{match}"):
        build_encoder({"name": "mini_clip", "checkpoint": located, "agent_centred": settings})


def test_agent_centred_needs_weights_with_a_locating_head():
    with pytest.raises(EncoderError, match="agent_centred: the weights .* no agent-locating head"):
        build_encoder({"name": "mini_clip", "checkpoint": None,
                       "agent_centred": {"width": 2, "weight": 0.5}})
    with pytest.raises(EncoderError, match="centred_widths: the base encoder has no agent"):
        AdapterFinetuner({"name": "mini_clip", "checkpoint": None}, "x",
                         adapter={"centred_widths": [1]})


def test_the_agent_centred_adapter_trains_caches_and_loads_through_the_adapter_plugin(
        located, tmp_path):
    write_store(tmp_path / "train.h5", lengths=(4, 3, 5))
    write_store(tmp_path / "val.h5", lengths=(3, 2))
    base = {"name": "mini_clip", "checkpoint": located}
    torch.manual_seed(0)
    model = AdapterFinetuner(base, "collect the coin", action_dim=15, idm_hidden=8,
                             adapter={"hidden": 16, "centred_widths": [1, 2, 4]})
    plain = AdapterFinetuner(base, "collect the coin", action_dim=15, idm_hidden=8,
                             adapter={"hidden": 16})
    extra = model.encoder.image_adapter.mlp[0].in_features - plain.encoder.image_adapter.mlp[
        0].in_features
    assert extra == 3 * model.encoder.embed_dim  # one pool of D per width
    data = FinetuneDataModule(str(tmp_path / "train.h5"), str(tmp_path / "val.h5"),
                              batch_size=4, cache_features=True)
    trainer = pl.Trainer(max_steps=2, logger=False, enable_checkpointing=False,
                         enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(model, data)
    frames = torch.from_numpy(data.train_set.store.step_frame(0))[None]
    cached = data.train_set.features[0:1]
    assert torch.allclose(model.encoder.image_adapter_input(frames), cached, atol=1e-5)
    trainer.save_checkpoint(tmp_path / "centred.ckpt")
    loaded = build_encoder({"name": "adapter", "checkpoint": str(tmp_path / "centred.ckpt")})
    assert loaded.centred_widths == (1.0, 2.0, 4.0)
    model.eval()
    with torch.no_grad():
        expected = model.encoder.encode_images(frames)
    assert torch.allclose(loaded.encode_images(frames), expected, atol=1e-5)
    for k, v in model.encoder.text_adapter.state_dict().items():
        assert torch.equal(loaded.text_adapter.state_dict()[k], v), k
