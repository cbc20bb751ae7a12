import json
from dataclasses import asdict, replace
from pathlib import Path

import lightning.pytorch as pl
import pytest
import torch
from gymnasium import spaces

from arp_lightning.cli import main, run
from arp_lightning.data.datamodule import TrajectoryDataModule
from arp_lightning.lightning_cli import action_dim, action_type, discrete_actions
from arp_lightning.losses import arp_dt_loss
from arp_lightning.models.arp_dt import ARPDecisionTransformer, ReturnLoss, TransformerShape
from arp_lightning.models.schedule import Optimization, warmup_cosine
from tests.tiny_store import write_tiny_store

ROOT = Path(__file__).resolve().parents[1]
CNN = {"name": "impala_cnn", "channels": [4, 4], "out_dim": 16, "pooled_size": 2}
SHAPE = TransformerShape(width=16, heads=2, dropout=0.0)


def tiny_model(**kwargs) -> ARPDecisionTransformer:
    torch.manual_seed(0)
    settings = dict(obs_encoder=CNN, transformer=SHAPE, context_length=4)
    return ARPDecisionTransformer(**{**settings, **kwargs}).eval()


def fit_args(store: str) -> list[str]:
    """``arp fit`` of configs/methods/arp_dt.yaml on Maze I on ``store``, tiny and for one
    batch."""
    return ["fit", "--config", str(ROOT / "configs/tasks/maze_i/fit.yaml"),
            "--config", str(ROOT / "configs/methods/arp_dt.yaml"),
            "--trainer.fast_dev_run=1", "--trainer.callbacks=[]",
            "--trainer.enable_progress_bar=false", "--trainer.enable_model_summary=false",
            f"--data.init_args.train={store}", f"--data.init_args.val={store}",
            "--data.init_args.features=null", "--data.init_args.num_workers=0",
            "--data.init_args.batch_size=4", f"--model.init_args.obs_encoder={json.dumps(CNN)}",
            "--model.init_args.transformer.width=16", "--model.init_args.transformer.heads=2"]


def inputs(b=2, k=4, s=1, seed=0):
    g = torch.Generator().manual_seed(seed)
    return dict(
        observations=torch.randint(0, 256, (b, k, s, 16, 16, 3), generator=g, dtype=torch.uint8),
        returns=torch.rand(b, k, generator=g) * 10,
        actions=torch.randint(0, 15, (b, k), generator=g),
        timesteps=torch.arange(k).repeat(b, 1),
        mask=torch.ones(b, k, dtype=torch.bool),
    )


def test_action_at_t_cannot_see_a_t_or_later():
    model = tiny_model()
    x = inputs()
    base = model(**x)["action_logits"]
    t = 1
    changed = dict(x)
    changed["actions"] = x["actions"].clone()
    changed["actions"][:, t:] = (x["actions"][:, t:] + 3) % 15
    changed["observations"] = x["observations"].clone()
    changed["observations"][:, t + 1 :] = 255 - x["observations"][:, t + 1 :]
    changed["returns"] = x["returns"].clone()
    changed["returns"][:, t + 1 :] += 5.0
    out = model(**changed)["action_logits"]
    assert torch.allclose(out[:, : t + 1], base[:, : t + 1], atol=1e-5)
    assert not torch.allclose(out[:, t + 1 :], base[:, t + 1 :], atol=1e-3)


def test_action_sees_current_return_but_return_head_does_not():
    model = tiny_model()
    x = inputs()
    base = model(**x)
    t = 2
    changed = dict(x, returns=x["returns"].clone())
    changed["returns"][:, t] += 7.0
    out = model(**changed)
    assert torch.allclose(out["return_pred"][:, : t + 1], base["return_pred"][:, : t + 1])
    assert not torch.allclose(out["return_pred"][:, t + 1], base["return_pred"][:, t + 1])
    assert not torch.allclose(out["action_logits"][:, t], base["action_logits"][:, t])


def test_without_the_timestep_embedding_actions_do_not_depend_on_t():
    x = inputs()
    later = dict(x, timesteps=x["timesteps"] + 37)
    with_time = tiny_model()
    without = tiny_model(transformer=replace(SHAPE, timestep_embedding=False))
    assert without.embed_timestep is None
    assert torch.equal(without(**x)["action_logits"], without(**later)["action_logits"])
    assert not torch.allclose(with_time(**x)["action_logits"],
                              with_time(**later)["action_logits"])


def test_padded_steps_are_invisible():
    model = tiny_model()
    x = inputs()
    x["mask"][:, :2] = False
    base = model(**x)["action_logits"]
    changed = dict(x, observations=x["observations"].clone(), returns=x["returns"].clone())
    changed["observations"][:, :2] = 7
    changed["returns"][:, :2] = -3.0
    out = model(**changed)["action_logits"]
    assert torch.isfinite(out).all()
    assert torch.allclose(out[:, 2:], base[:, 2:], atol=1e-5)


def test_loss_equals_direct_computation():
    g = torch.Generator().manual_seed(1)
    logits = torch.randn(2, 3, 5, generator=g)
    actions = torch.randint(0, 5, (2, 3), generator=g)
    pred, ret = torch.randn(2, 3, generator=g), torch.randn(2, 3, generator=g)
    mask = torch.tensor([[False, True, True], [True, True, True]])
    loss, parts = arp_dt_loss(logits, actions, pred, ret, mask, return_weight=0.5)
    ce = sum(-logits[b, t].log_softmax(-1)[actions[b, t]] for b, t in mask.nonzero()) / 5
    mse = sum((pred[b, t] - ret[b, t]) ** 2 for b, t in mask.nonzero()) / 5
    assert torch.allclose(parts["action_ce"], ce)
    assert torch.allclose(loss, ce + 0.5 * mse)
    no_return, _ = arp_dt_loss(logits, actions, pred, ret, mask, return_weight=0.0)
    assert torch.allclose(no_return, ce)


def test_return_weight_zero_removes_the_return_head():
    assert tiny_model(return_loss=ReturnLoss(weight=0.0)).return_head is None
    assert tiny_model(return_loss={"weight": 0.001}).return_head is not None


def test_a_bias_free_return_embedding_embeds_a_zero_return_as_zero():
    model = tiny_model(return_loss={"embedding_bias": False})
    assert model.embed_condition.bias is None
    width = model.embed_condition.out_features
    assert torch.equal(model.embed_condition(torch.zeros(3, 1)), torch.zeros(3, width))
    assert tiny_model().embed_condition.bias is not None  # the Decision Transformer's default


def test_warmup_then_cosine():
    assert warmup_cosine(0, 10, 100) == pytest.approx(0.1)
    assert warmup_cosine(9, 10, 100) == pytest.approx(1.0)
    assert warmup_cosine(55, 10, 100) == pytest.approx(0.5)
    assert warmup_cosine(100, 10, 100) == pytest.approx(0.0)


def test_fit_reduces_loss_and_reloads(tmp_path):
    store = str(write_tiny_store(tmp_path / "train.h5"))
    dm = TrajectoryDataModule(store, store, batch_size=8, num_workers=0)
    model = tiny_model(optim=Optimization(lr=3e-3, warmup_steps=2)).train()
    dm.setup("fit")
    batch = next(iter(dm.val_dataloader()))
    before = model.loss(batch)[0].item()
    pl.seed_everything(0)
    trainer = pl.Trainer(
        max_epochs=15, logger=False, enable_progress_bar=False, default_root_dir=tmp_path,
        enable_model_summary=False,
    )
    trainer.fit(model, datamodule=dm)
    model.eval()
    assert model.loss(batch)[0].item() < before
    ckpt = trainer.checkpoint_callback.best_model_path
    saved = torch.load(ckpt, weights_only=True)["hyper_parameters"]  # plain groups
    assert saved["optim"] == asdict(Optimization(lr=3e-3, warmup_steps=2))
    assert saved["transformer"] == asdict(SHAPE)
    again = ARPDecisionTransformer.load_from_checkpoint(ckpt).eval()
    assert again.optim == model.optim and again.return_loss == model.return_loss
    assert torch.allclose(again.loss(batch)[0], model.loss(batch)[0])


def test_the_cli_gives_the_model_the_data_s_windows_and_actions(tmp_path):
    store = str(write_tiny_store(tmp_path / "train.h5", num_actions=7))
    cli = run([*fit_args(store), "--data.init_args.context_length=3",
               "--data.init_args.frame_stack=2"])
    h = cli.model.hparams
    assert (h.context_length, h.frame_stack, h.num_actions, h.goal_conditioned) == (3, 2, 7, False)
    assert cli.model.action_head.out_features == 7
    assert h.transformer["width"] == 16 and h.optim["warmup_steps"] == 200  # the config's


@pytest.mark.parametrize("given, source", [
    ("--model.init_args.context_length=3", r"data\.init_args\.context_length; set it there"),
    ("--model.init_args.goal_conditioned=true", r"data\.init_args\.goal; set it there"),
    ("--model.init_args.num_actions=7", "the action space of the data's training store"),
])
def test_a_value_the_model_takes_from_its_data_given_to_the_model_is_one_clear_error(
        tmp_path, given, source):
    key = given[2:].split("=")[0]
    with pytest.raises(SystemExit, match=rf"^arp fit: error: {key} \(the command line\): the "
                                         rf"model takes it from {source}"):
        main([*fit_args(str(tmp_path / "train.h5")), given])


def test_a_config_that_still_gives_the_model_its_window_is_one_clear_error(tmp_path):
    old = tmp_path / "old.yaml"
    old.write_text("model:\n  init_args:\n    frame_stack: 2\n")
    with pytest.raises(SystemExit, match=rf"^arp fit: error: model\.init_args\.frame_stack "
                                         rf"\({old}\): the model takes it from "
                                         r"data\.init_args\.frame_stack; set it there$"):
        main([*fit_args(str(tmp_path / "train.h5")), "--config", str(old)])


def test_the_action_space_as_the_models_read_it():
    discrete, box = spaces.Discrete(7), spaces.Box(-1.0, 1.0, (4,))
    assert (discrete_actions(discrete), action_dim(discrete), action_type(discrete)) == (
        7, 7, "discrete")
    assert (discrete_actions(box), action_dim(box), action_type(box)) == (None, 4, "continuous")
    with pytest.raises(ValueError, match=r"^model\.num_actions: ARP-DT predicts one of .* "
                                         r"discrete actions, got None"):
        tiny_model(num_actions=None)


def test_unknown_conditioning():
    with pytest.raises(ValueError, match="model.conditioning"):
        tiny_model(conditioning="goal")
