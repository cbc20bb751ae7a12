import math

import numpy as np
import pytest
import torch

from arp_lightning.cli import main, run
from arp_lightning.data.finetune_data import FinetuneDataModule, TransitionDataset
from arp_lightning.encoder import EncoderError, build_encoder
from arp_lightning.losses import idm_loss, vip_loss
from arp_lightning.models.adapter_finetuner import AdapterFinetuner
from arp_lightning.reward import RewardModel, build_reward
from arp_lightning.store import TrajectoryStore
from tests.store_fixtures import write_store

BASE = {"name": "mini_clip", "checkpoint": None}
INSTRUCTION = "collect the coin"


def test_vip_loss_matches_a_hand_computation():
    v_first = torch.tensor([1.0, 3.0])
    v_t = torch.tensor([0.5, 2.0, -1.0])
    v_next = torch.tensor([1.0, 2.5, 0.0])
    reward = torch.tensor([-1.0, -1.0, 0.0])
    for gamma in (0.9, 0.5):
        pairs = zip([0.5, 2.0, -1.0], [-1, -1, 0], [1, 2.5, 0], strict=True)
        td = [v - r - gamma * n for v, r, n in pairs]
        expected = (1 - gamma) * -2.0 + math.log(sum(math.exp(x) for x in td) / 3)
        got = vip_loss(v_first, v_t, v_next, reward, gamma)
        assert got.item() == pytest.approx(expected, rel=1e-6)
    assert vip_loss(v_first, v_t, v_next, reward, 0.9) != vip_loss(v_first, v_t, v_next, reward,
                                                                    0.5)


def test_idm_loss_is_cross_entropy_or_mse():
    logits = torch.tensor([[2.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    expected = -(math.log(math.e**2 / (math.e**2 + 2)) + math.log(math.e / (math.e + 2))) / 2
    assert idm_loss(logits, torch.tensor([0, 1])).item() == pytest.approx(expected, rel=1e-6)
    pred, target = torch.tensor([[0.5, 1.0]]), torch.tensor([[0.0, 0.0]])
    assert idm_loss(pred, target).item() == pytest.approx((0.25 + 1.0) / 2)


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    root = tmp_path_factory.mktemp("ft")
    write_store(root / "train.h5", lengths=(4, 3, 5))
    write_store(root / "val.h5", lengths=(3, 2))
    return root / "train.h5", root / "val.h5"


def _model(**kw):
    torch.manual_seed(0)
    return AdapterFinetuner(BASE, INSTRUCTION, adapter={"hidden": 16}, idm_hidden=8, **kw)


def _batch(dataset, n=6):
    return torch.utils.data.default_collate([dataset[i] for i in range(n)])


def test_transitions_pair_o_t_with_o_next_and_the_action_taken_at_t(stores):
    store = TrajectoryStore(stores[0])
    data = TransitionDataset(store)
    actions = store.read("actions")
    assert len(data) == store.num_steps == 12
    for i in range(len(data)):
        item = data[i]
        e = int(np.searchsorted(store.offsets, i, side="right") - 1)
        t = i - store.offsets[e]
        assert item["action"].item() == actions[i]  # a_t, not the episode's first action
        ep = store.episode(e)
        nxt = ep.final_frame if t == ep.actions.size - 1 else ep.frames[t + 1]
        np.testing.assert_array_equal(item["obs"].numpy(), ep.frames[t])
        np.testing.assert_array_equal(item["next"].numpy(), nxt)
        np.testing.assert_array_equal(item["first"].numpy(), ep.frames[0])
        into_goal = t == ep.actions.size - 1 and ep.success
        assert item["reward"].item() == (0.0 if into_goal else -1.0)


def test_loss_is_vip_plus_beta_idm_and_only_adapters_and_idm_head_learn(stores):
    batch = _batch(TransitionDataset(TrajectoryStore(stores[0])))
    for beta in (0.0, 2.0):
        model = _model(beta=beta)
        out = model.losses(batch)
        assert out["loss"].item() == pytest.approx((out["vip"] + beta * out["idm"]).item())
        out["loss"].backward()
        for name, p in model.named_parameters():
            learns = name.startswith(("encoder.image_adapter", "encoder.text_adapter"))
            learns = learns or (name.startswith("idm_head") and beta > 0)
            if learns:
                assert p.grad is not None and p.grad.abs().sum() > 0, name
            else:
                assert p.grad is None or p.grad.abs().sum() == 0, name
    idm_only = _model(vip_weight=0.0).losses(batch)
    assert idm_only["loss"].item() == pytest.approx(2.0 * idm_only["idm"].item())


def test_cached_features_give_the_same_losses_as_frames(stores):
    model = _model().eval()
    frames = FinetuneDataModule(str(stores[0]), str(stores[1]))
    cached = FinetuneDataModule(str(stores[0]), str(stores[1]), cache_features=True)
    frames.setup()
    cached.use_feature_cache(model.encoder)
    a, b = _batch(frames.train_set), _batch(cached.train_set)
    assert b["obs"].dtype == torch.float32 and a["obs"].dtype == torch.uint8
    la, lb = model.losses(a), model.losses(b)
    for key in ("vip", "idm"):
        assert la[key].item() == pytest.approx(lb[key].item(), rel=1e-5, abs=1e-6)


def test_bad_data_settings_are_one_line_errors(stores):
    with pytest.raises(ValueError, match="data.cache_features: cached features cannot be"):
        FinetuneDataModule("a", "b", cache_features=True, augment={"hue": 0.1})


def test_augmented_transitions_share_one_jitter_and_stay_uint8(stores):
    dm = FinetuneDataModule(str(stores[0]), str(stores[1]),
                            augment={"brightness": 0.5, "degrees": 0.0})
    dm.setup()
    torch.manual_seed(1)  # a brightness factor of 1.26
    item = dm.train_set[9]
    plain = TransitionDataset(TrajectoryStore(stores[0]))[9]
    assert item["obs"].dtype == torch.uint8
    assert not torch.equal(item["obs"], plain["obs"])
    # uniform frames: one brightness factor for all three frames of the sample
    ratios = [item[k].float().mean() / plain[k].float().mean().clamp(min=1) for k in
              ("first", "obs", "next") if plain[k].float().mean() > 20]
    assert max(ratios) - min(ratios) < 0.05


def test_finetune_from_the_cli_then_label_and_online_rewards_agree(stores, tmp_path):
    train, val = stores
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(
        "trainer:\n  callbacks:\n"
        "    - class_path: lightning.pytorch.callbacks.ModelCheckpoint\n"
        f"      init_args: {{dirpath: {tmp_path}/ckpt, monitor: val/loss, filename: best}}\n"
    )
    cli = run([
        "fit", "--config", "configs/tasks/maze_i/finetune.yaml", "--config", str(overlay),
        "--trainer.max_steps", "3", "--trainer.max_epochs", "1",
        "--trainer.default_root_dir", str(tmp_path), "--trainer.logger", "false",
        "--trainer.enable_progress_bar", "false",
        "--model.init_args.encoder", '{"name": "mini_clip", "checkpoint": null}',
        "--model.init_args.instruction", INSTRUCTION,
        "--model.init_args.adapter.hidden", "16", "--model.init_args.idm_hidden", "8",
        "--model.init_args.lr", "0.01",
        "--model.init_args.adapter.centred_widths", "[]",  # random weights: no locating head
        "--data.init_args.train_store", str(train), "--data.init_args.val_store", str(val),
        "--data.init_args.batch_size", "4",
    ])
    best = cli.trainer.checkpoint_callback.best_model_path
    assert best == f"{tmp_path}/ckpt/best.ckpt"
    ckpt = torch.load(best, weights_only=True)
    assert not any(k.startswith("encoder.base.") for k in ckpt["state_dict"])
    # the IDM head's outputs are the store's Discrete(15), linked from the data
    assert ckpt["hyper_parameters"]["action_dim"] == 15 == cli.model.idm_head[-1].out_features
    assert ckpt["hyper_parameters"]["adapter"] == {"hidden": 16, "ratio": 0.2,
                                                   "centred_widths": []}
    spec = {"name": "adapter", "checkpoint": best}
    main(["label", "--stores", f"[{train}]", "--name", "plus", "--encoder", str(spec),
          "--instruction", INSTRUCTION])
    store = TrajectoryStore(train)
    labelled = store.read("labels/plus/reward")
    encoder = build_encoder(spec)
    trained = cli.model.encoder.image_adapter.state_dict()
    for k, v in encoder.image_adapter.state_dict().items():
        assert torch.equal(v, trained[k]), k
    online = RewardModel(encoder, build_reward({"name": "cosine"}), INSTRUCTION)
    frames = np.concatenate([store.episode(e).frames for e in range(store.num_episodes)])
    np.testing.assert_allclose(online.rewards(frames).numpy(), labelled, rtol=1e-5, atol=1e-5)
    base_only = RewardModel(build_encoder(BASE), build_reward({"name": "cosine"}), INSTRUCTION)
    assert not np.allclose(base_only.rewards(frames).numpy(), labelled)


def test_adapter_checkpoint_errors(tmp_path, stores):
    with pytest.raises(EncoderError, match="adapter checkpoint .* not found"):
        build_encoder({"name": "adapter", "checkpoint": str(tmp_path / "none.ckpt")})
    model = _model()
    ckpt = {"hyper_parameters": dict(model.hparams), "state_dict": model.state_dict(),
            "base_fingerprint": "0" * 16}
    path = tmp_path / "other.ckpt"
    torch.save(ckpt, path)
    with pytest.raises(EncoderError, match="fine-tuned on a different base encoder"):
        build_encoder({"name": "adapter", "checkpoint": str(path)})
