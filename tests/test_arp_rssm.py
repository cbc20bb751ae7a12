"""ARP-RSSM and the RSSM baseline: loss terms, the return's path into the posterior, the
recurrent state carried through batched rollouts, and tiny fits and evaluations on Pick Up
Cup (ARP-RSSM+ pipeline included) and on Maze I through the CLI."""

import json
import math
from pathlib import Path

import gymnasium
import lightning.pytorch as pl
import numpy as np
import pytest
import torch
import torch.nn.functional as F
import yaml

from arp_lightning.cli import main
from arp_lightning.data.datamodule import TrajectoryDataModule
from arp_lightning.errors import ConfigError
from arp_lightning.evaluation.rollout import OnlineReturn, reward_model_from_label, rollout
from arp_lightning.losses import (
    action_nll,
    arp_rssm_loss,
    categorical_kl,
    gaussian_kl,
    kl_balanced,
    observation_nll,
    return_nll,
)
from arp_lightning.models.arp_rssm import ARPRSSM
from arp_lightning.models.mvmae import MAEFrameEncoder
from arp_lightning.models.mvmae_pretrain import MVMAEPretraining
from arp_lightning.models.vision import ConvEncoder, spatial_softmax

ROOT = Path(__file__).parent.parent
TINY = {"rssm": {"deter": 16, "groups": 4, "classes": 4, "hidden": 16, "return_embed": 4},
        "vision": {"depth": 4}}
TINY_ARGS = [f"--model.init_args.{group}.{k}={v}" for group, fields in TINY.items()
             for k, v in fields.items()]
PICKUP = {"train": "arp/PickUpCup-train-v0", "test": "arp/PickUpCup-test-v0"}
PICKUP_FIT = "configs/tasks/pickup_cup/fit.yaml"
LABEL = {"encoder": '{"name": "mini_clip", "checkpoint": null}',
         "reward": '{"name": "cosine", "scale": 100.0}',
         "instruction": "grasp the red cup and lift it off the surface with the robotic arm.",
         "reward_offset": 20.0, "return_scale": 100.0}


def tiny_model(rssm: dict | None = None, vision: dict | None = None, **kwargs) -> ARPRSSM:
    """A tiny model; ``rssm`` and ``vision`` change fields of the tiny groups."""
    torch.manual_seed(0)
    return ARPRSSM(rssm={**TINY["rssm"], **(rssm or {})},
                   vision={**TINY["vision"], **(vision or {})}, **kwargs)


def window_batch(b=2, k=3, action_type="continuous", seed=0):
    g = torch.Generator().manual_seed(seed)
    actions = (torch.rand(b, k, 4, generator=g) * 2 - 1 if action_type == "continuous"
               else torch.randint(0, 4, (b, k), generator=g))
    return {"frames": torch.randint(0, 256, (b, k, 1, 64, 64, 3), generator=g, dtype=torch.uint8),
            "returns": torch.rand(b, k, generator=g), "actions": actions,
            "target_actions": actions, "mask": torch.ones(b, k, dtype=torch.bool)}


# --- the loss terms ---------------------------------------------------------------------
def test_gaussian_nll_terms_match_hand_computations():
    pred = torch.tensor([[[[0.5, -0.5]]], [[[0.0, 1.0]]]])  # two frames [1, 1, 2]
    target = torch.zeros(2, 1, 1, 2)
    # 0.5 * summed squared error per frame: 0.25 and 0.5, mean 0.375
    assert observation_nll(pred, target).item() == pytest.approx(0.375)
    assert observation_nll(pred, target, torch.tensor([False, True])).item() == pytest.approx(0.5)
    r_hat, r = torch.tensor([[1.0, 2.0], [0.0, 0.0]]), torch.tensor([[0.0, 0.0], [0.0, 3.0]])
    mask = torch.tensor([[True, True], [False, True]])
    assert return_nll(r_hat, r, mask).item() == pytest.approx((0.5 + 2.0 + 4.5) / 3)
    a_hat, a = torch.tensor([[0.5, 0.0, 0.0, 1.0]]), torch.tensor([[0.0, 0.0, 1.0, -1.0]])
    assert action_nll(a_hat, a).item() == pytest.approx(0.5 * (0.25 + 1.0 + 4.0))


def test_discrete_action_nll_is_cross_entropy_over_valid_steps():
    logits = torch.tensor([[[2.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    actions, mask = torch.tensor([[0, 1]]), torch.tensor([[False, True]])
    assert action_nll(logits, actions, mask).item() == pytest.approx(
        -math.log(math.e / (math.e + 2)), rel=1e-6)


def test_kl_balancing_with_free_nats_matches_a_hand_computation():
    q = torch.log(torch.tensor([[[0.5, 0.5]], [[0.9, 0.1]]]))  # two steps, one group of 2
    p = torch.log(torch.tensor([[[0.9, 0.1]], [[0.5, 0.5]]]))
    kl = [0.5 * math.log(0.5 / 0.9) + 0.5 * math.log(0.5 / 0.1),
          0.9 * math.log(0.9 / 0.5) + 0.1 * math.log(0.1 / 0.5)]
    assert categorical_kl(q, p).tolist() == pytest.approx(kl, rel=1e-5)
    assert kl_balanced(q, p, free_nats=0.0).item() == pytest.approx(sum(kl) / 2, rel=1e-5)
    floor = 0.45  # between the two KLs (0.51 and 0.37): the second step counts 0.45
    assert kl_balanced(q, p, free_nats=floor).item() == pytest.approx((kl[0] + floor) / 2, rel=1e-5)
    # the balance splits the gradient (prior 0.8, posterior 0.2), not the value
    q, p = q.clone().requires_grad_(), p.clone().requires_grad_()
    kl_balanced(q, p, balance=0.8, free_nats=0.0).backward()
    qa, pa = q.grad.clone(), p.grad.clone()
    q.grad, p.grad = None, None
    categorical_kl(q, p).mean().backward()
    assert torch.allclose(qa, 0.2 * q.grad, atol=1e-6) and torch.allclose(pa, 0.8 * p.grad,
                                                                           atol=1e-6)


def test_gaussian_kl_matches_torch_and_is_balanced_and_floored_like_the_categorical_one():
    g = torch.Generator().manual_seed(0)
    q, p = torch.randn(3, 5, 2, generator=g), torch.randn(3, 5, 2, generator=g)  # 3 steps, 5 dims
    normal = [torch.distributions.Normal(x[..., 0], F.softplus(x[..., 1]) + 0.1) for x in (q, p)]
    expected = torch.distributions.kl_divergence(*normal).sum(-1)
    assert torch.allclose(gaussian_kl(q, p, 0.1), expected, atol=1e-5)
    assert torch.allclose(gaussian_kl(q, q, 0.1), torch.zeros(3), atol=1e-6)
    floor = float(expected.median())
    value = kl_balanced(q, p, free_nats=floor, latent="gaussian", min_std=0.1)
    assert value.item() == pytest.approx(expected.clamp(min=floor).mean().item(), rel=1e-5)


def test_arp_rssm_loss_sums_the_weighted_terms():
    obs, ret, act, kl = (torch.tensor(x) for x in (10.0, 2.0, 3.0, 4.0))
    loss, parts = arp_rssm_loss(obs, ret, act, kl, beta=0.5, return_weight=2.0, action_weight=3.0)
    assert loss.item() == pytest.approx(10 + 4 + 9 + 2)
    assert set(parts) == {"observation_nll", "return_nll", "action_nll", "kl"}
    loss, parts = arp_rssm_loss(obs, None, act, kl)
    assert loss.item() == pytest.approx(17.0) and "return_nll" not in parts


# --- the model ----------------------------------------------------------------------------
@pytest.mark.parametrize("latent", ["categorical", "gaussian"])
def test_the_posterior_uses_the_return_only_under_return_conditioning(latent):
    for conditioning in ("return", "none"):
        model = tiny_model(conditioning=conditioning, rssm={"latent": latent})  # sampled z
        batch = window_batch()
        returns = batch["returns"].requires_grad_()
        out = model(batch["frames"], returns, batch["actions"], batch["mask"])
        grad = torch.autograd.grad(out["posterior_logits"][:, 0].sum(), returns,
                                   allow_unused=True, retain_graph=True)[0]
        if conditioning == "none":
            assert grad is None or not grad.any()
            assert "return_pred" not in out and model.return_head is None
        else:
            assert grad[:, 0].abs().sum() > 0 and not grad[:, 1:].any()
            # the prior p(s_t | s_{t-1}, a_{t-1}) never sees R_t
            prior = torch.autograd.grad(out["prior_logits"][:, 1].sum(), returns)[0]
            assert prior[:, 0].abs().sum() > 0 and not prior[:, 1:].any()
            assert out["return_pred"].shape == (2, 3)


def test_padded_steps_leave_the_initial_state_so_windows_begin_like_episodes():
    model = tiny_model(action_type="discrete").eval()
    batch = window_batch(k=4, action_type="discrete")
    padded = {**batch, "mask": torch.tensor([[False, False, True, True]] * 2)}
    out = model(padded["frames"], padded["returns"], padded["actions"], padded["mask"])
    plain = model(*(batch[k][:, 2:] for k in ("frames", "returns", "actions", "mask")))
    assert torch.allclose(out["features"][:, 2:], plain["features"], atol=1e-6)
    assert torch.allclose(out["action"][:, 2:], plain["action"], atol=1e-6)


@pytest.mark.parametrize("latent", ["categorical", "gaussian"])
def test_training_loss_backpropagates_into_every_part(latent):
    model = tiny_model(rssm={"latent": latent})
    loss, parts, _ = model.loss(window_batch())
    loss.backward()
    assert set(parts) == {"observation_nll", "return_nll", "action_nll", "kl"}
    assert all(p.grad is not None for name, p in model.named_parameters()), [
        name for name, p in model.named_parameters() if p.grad is None]


def test_the_policy_imitates_the_target_actions_and_the_dynamics_read_the_executed_ones():
    """A recovery demonstration's mistake is played (the RSSM's a_t input) but not imitated:
    the action NLL is against ``target_actions`` (the expert's intended moves)."""
    model = tiny_model(rssm={"latent": "gaussian"}).eval()
    batch = window_batch()
    meant = {**batch, "target_actions": batch["actions"].flip(-1)}
    _, same, out = model.loss(batch)
    _, other, out_meant = model.loss(meant)
    torch.testing.assert_close(out_meant["features"], out["features"])  # same inputs
    torch.testing.assert_close(other["action_nll"],
                               action_nll(out["action"], meant["target_actions"], batch["mask"]))
    assert not torch.isclose(other["action_nll"], same["action_nll"])


def test_gaussian_latents_are_sampled_in_training_and_their_mean_in_eval():
    model = tiny_model(rssm={"latent": "gaussian", "groups": 6})
    assert model.rssm.feature_dim == TINY["rssm"]["deter"] + 6
    assert model.rssm.initial(2, "cpu")[1].shape == (2, 6)
    stats = torch.randn(2, 6, 2)
    a, b = model.rssm.latent(stats), model.rssm.latent(stats)
    assert a.shape == (2, 6) and not torch.allclose(a, b)
    model.eval()
    assert torch.equal(model.rssm.latent(stats), stats[..., 0])
    out = model(*(window_batch()[k] for k in ("frames", "returns", "actions", "mask")))
    assert out["posterior_logits"].shape == (2, 3, 6, 2) and out["features"].shape == (2, 3, 22)


def _saturate_posterior(model: ARPRSSM) -> None:
    """Make the posterior ignore its inputs and sit at one code (categorical: every softmax
    saturated on class 0) or at the Gaussian's std floor: the collapsed state of Pick Up Cup."""
    last = model.rssm.posterior[-1]
    with torch.no_grad():
        last.weight.mul_(1e-3)
        bias = last.bias.view(model.rssm.groups, model.rssm.stats)
        bias.zero_()
        bias[:, 0] = 50.0 if model.rssm.kind == "categorical" else 0.0
        if model.rssm.kind == "gaussian":
            bias[:, 1] = -50.0


def test_a_collapsed_categorical_posterior_passes_the_action_loss_no_gradient_a_gaussian_does():
    """Why Pick Up Cup uses Gaussian latents: once the categorical posterior of o_0 saturates,
    the straight-through gradient of the action NLL to the encoder is zero, so the state can
    never learn the cup's position again; the Gaussian's pathwise gradient survives."""
    batch = window_batch()
    grads = {}
    for latent in ("categorical", "gaussian"):
        model = tiny_model(rssm={"latent": latent})
        _saturate_posterior(model)
        out = model(batch["frames"], batch["returns"], batch["actions"], batch["mask"])
        loss = action_nll(out["action"], batch["actions"], batch["mask"])
        grads[latent] = torch.autograd.grad(loss, list(model.obs_encoder.parameters()))
    assert all(g.abs().max() < 1e-12 for g in grads["categorical"])
    assert sum(g.abs().sum() for g in grads["gaussian"]) > 1e-6


def test_bad_settings_are_one_line_errors(pickup_stores):
    with pytest.raises(ValueError, match="model.rssm.latent must be 'categorical' or 'gaussian'"):
        ARPRSSM(rssm={"latent": "vq"})
    with pytest.raises(ValueError, match="model.conditioning must be 'return' or 'none'"):
        ARPRSSM(conditioning="text")
    with pytest.raises(ValueError, match="model.action_type must be"):
        ARPRSSM(action_type="box")
    dm = TrajectoryDataModule(str(pickup_stores / "train.h5"), label=None, num_workers=0)
    trainer = pl.Trainer(fast_dev_run=1, logger=False, enable_progress_bar=False,
                         enable_model_summary=False)
    with pytest.raises(ValueError, match=r"model.conditioning 'return' needs data.label"):
        trainer.fit(tiny_model(), datamodule=dm)


# --- rollouts -----------------------------------------------------------------------------
@pytest.mark.parametrize("latent", ["categorical", "gaussian"])
def test_batched_rollouts_carry_the_recurrent_state_as_the_model_over_whole_episodes(latent):
    policy = tiny_model(rssm={"latent": latent}).eval()
    steps = []
    act_step = policy.act_step

    def recording(*args, **kwargs):
        actions, features, state = act_step(*args, **kwargs)
        steps.append(actions)
        return actions, features, state

    levels = [3, 4, 5]
    kwargs = dict(online=OnlineReturn(reward_model_from_label(LABEL), LABEL, 1.0), record=3,
                  keep_hidden=True, env_kwargs={"max_episode_steps": 4})
    batched = rollout(policy, PICKUP["train"], levels, batch_size=3, **kwargs)
    policy.act_step = recording
    single = rollout(policy, PICKUP["train"], levels, batch_size=1, **kwargs)
    for a, b in zip(batched, single, strict=True):
        assert (a.level, a.success, a.length) == (b.level, b.success, b.length)
        assert np.allclose(a.rewards, b.rewards, atol=1e-4)
        assert np.allclose(a.returns, b.returns, atol=1e-4)
        assert torch.allclose(torch.stack(a.hidden), torch.stack(b.hidden), atol=1e-4)
    # the state carried step by step is the model's over the whole episode (training path)
    for r in single:
        taken = torch.cat([steps.pop(0) for _ in range(r.length)])
        frames = torch.from_numpy(np.stack(r.frames[:-1]))[None, :, None]
        out = policy(frames, torch.tensor([r.returns]), taken[None],
                     torch.ones(1, r.length, dtype=torch.bool))
        assert torch.allclose(out["features"][0], torch.stack(r.hidden), atol=1e-4)
    assert not steps


def test_rollouts_keep_the_info_entries_asked_for_from_the_reset_on():
    """What an agent did (bench_after_miss): the gripper's place before every move and after
    the last, per episode, whatever episode it shares a batch with."""
    policy = tiny_model().eval()
    kwargs = dict(env_kwargs={"max_episode_steps": 3}, keep_info=("gripper_position",))
    batched = rollout(policy, PICKUP["train"], [3, 4], batch_size=2, **kwargs)
    env = gymnasium.make(PICKUP["train"], max_episode_steps=3)
    for r in batched:
        positions = np.stack(r.info["gripper_position"])
        assert positions.shape == (r.length + 1, 3)
        _, info = env.reset(options={"level": r.level})
        assert np.allclose(positions[0], info["gripper_position"])
        assert not np.allclose(positions[0], positions[-1])  # the untrained policy moved it
    env.close()
    with pytest.raises(ValueError, match="keep_info: the env's info has no 'elbow'"):
        rollout(policy, PICKUP["train"], [3], keep_info=("elbow",),
                env_kwargs={"max_episode_steps": 3})


# --- through the CLI ------------------------------------------------------------------------
def _collect(root: Path, env: str, expert: str, train: int, val: int, **env_kwargs) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    config = root / "collect.yaml"
    config.write_text(yaml.safe_dump({
        "env": env, "expert": expert, "out_dir": str(root),
        "env_kwargs": {"frame_size": 64, **env_kwargs},
        "splits": {"train": {"episodes": train, "seed": 0},
                   "val": {"episodes": val, "seed": 1, "start_level": 500, "num_levels": 500}},
    }))
    main(["collect", "--config", str(config)])
    main(["label", "--stores", f"[{root}/train.h5, {root}/val.h5]",
          "--encoder", "{name: mini_clip, checkpoint: null}"])
    return root


@pytest.fixture(scope="module")
def pickup_stores(tmp_path_factory):
    return _collect(tmp_path_factory.mktemp("pickup"), PICKUP["train"], "pickup_cup_script", 4, 2)


@pytest.fixture(scope="module")
def two_view_stores(tmp_path_factory):
    """Pick Up Cup demos with the wrist camera recorded beside the front one."""
    return _collect(tmp_path_factory.mktemp("two_views"), PICKUP["train"], "pickup_cup_script",
                    3, 2, wrist_camera=True)


@pytest.fixture(scope="module")
def mvmae_run(two_view_stores, tmp_path_factory):
    """A few steps of the multi-view masked autoencoder's pretraining through `arp fit`, on
    both views of the demos; its TensorBoard run and last checkpoint."""
    root, stores = tmp_path_factory.mktemp("mvmae"), two_view_stores
    checkpoint = {"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                  "init_args": {"dirpath": str(root / "checkpoints"), "save_last": True}}
    tiny = {"dim": 16, "depth": 1, "heads": 2, "decoder_dim": 8, "decoder_depth": 1,
            "decoder_heads": 2}
    main(["fit", "--config", str(ROOT / "configs/tasks/pickup_cup/mvmae.yaml"),
          "--trainer.max_steps=3", "--trainer.val_check_interval=3",
          "--trainer.log_every_n_steps=1", "--trainer.enable_progress_bar=false",
          f"--trainer.logger.init_args.save_dir={root}", "--trainer.logger.init_args.version=0",
          f"--trainer.callbacks=[{json.dumps(checkpoint)}]",
          f"--data.init_args.train={stores}/train.h5", f"--data.init_args.val={stores}/val.h5",
          "--data.init_args.batch_size=4",
          *(f"--model.init_args.{k}={v}" for k, v in tiny.items())])
    return root / "mvmae" / "version_0", root / "checkpoints" / "last.ckpt"


def _fit(configs: tuple[str, ...], root: Path, name: str, stores: Path, *extra: str) -> Path:
    main(["fit", *(arg for config in configs for arg in ("--config", str(ROOT / config))),
          "--trainer.max_epochs=1",
          "--trainer.enable_progress_bar=false", f"--trainer.logger.init_args.save_dir={root}",
          f"--trainer.logger.init_args.version={name}",
          f"--data.init_args.train={stores}/train.h5", f"--data.init_args.val={stores}/val.h5",
          "--data.init_args.num_workers=0", "--data.init_args.batch_size=4", *TINY_ARGS, *extra])
    (ckpt,) = (root / "tensorboard" / name / "checkpoints").glob("*.ckpt")
    return ckpt


def _assert_the_outcomes_account_for_every_episode(result: dict, limit: int) -> None:
    """Pick Up Cup's evaluation capped at ``limit`` steps (the env's own cap is 50): every
    episode ended in one of the env's outcomes, success among them, and those that timed out
    ran all ``limit`` steps."""
    for env in ("train", "test"):
        shares = {key.rsplit("/", 1)[1]: share for key, share in result.items()
                  if key.startswith(f"{env}/outcome/")}
        assert set(shares) == {"success", "distractor_lifted", "target_fallen", "timed_out"}
        assert sum(shares.values()) == pytest.approx(1.0)
        assert shares["success"] == result[f"{env}/success_rate"]
        assert shares["timed_out"] * limit <= result[f"{env}/episode_length"] <= limit


def _tags(run: Path) -> dict:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    return EventAccumulator(str(run)).Reload().Tags()


@pytest.mark.slow
def test_pickup_cup_arp_rssm_plus_and_the_baseline_fit_and_evaluate_through_the_cli(
        pickup_stores, tmp_path):
    stores = pickup_stores
    rollouts = {"class_path": "arp_lightning.callbacks.rollout.RolloutEvaluation",
                "init_args": {"envs": {"test": PICKUP["test"]}, "episodes": 2, "quantile": 0.5,
                              "expert": "pickup_cup_script", "videos": 1,
                              "cache_dir": str(tmp_path / "cache"),
                              "env_kwargs": {"max_episode_steps": 3}}}
    # ARP-RSSM+: adapters fine-tuned with VIP + a continuous IDM head, relabel, train
    best = {"class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
            "init_args": {"dirpath": str(tmp_path / "finetune"), "monitor": "val/loss",
                          "filename": "best"}}
    main(["fit", "--config", str(ROOT / "configs/tasks/pickup_cup/finetune.yaml"),
          "--trainer.limit_train_batches=2", "--trainer.max_epochs=1", "--trainer.logger=false",
          "--trainer.enable_progress_bar=false",
          f"--trainer.callbacks=[{json.dumps(best)}]",
          "--model.init_args.encoder={name: mini_clip, checkpoint: null}",
          "--model.init_args.adapter.hidden=16", "--model.init_args.idm_hidden=8",
          f"--data.init_args.train_store={stores}/train.h5",
          f"--data.init_args.val_store={stores}/val.h5", "--data.init_args.batch_size=4"])
    main(["label", "--config", str(ROOT / "configs/tasks/pickup_cup/label.yaml"),
          "--config", str(ROOT / "configs/tasks/pickup_cup/label_plus.yaml"),
          "--stores", f"[{stores}/train.h5, {stores}/val.h5]", "--report_dir", "null",
          "--encoder", f"{{name: adapter, checkpoint: {tmp_path}/finetune/best.ckpt}}"])
    plus = _fit((PICKUP_FIT, "configs/methods/arp_rssm_plus.yaml"), tmp_path, "plus", stores,
                f"--trainer.callbacks=[{json.dumps(rollouts)}]")
    tags = _tags(tmp_path / "tensorboard" / "plus")
    assert "val/frames_reconstruction_open_loop" in tags["images"]
    assert "rollout/test/video_0" in tags["images"]
    assert {"val/return_prediction", "rollout/test/reward_curves"} <= set(tags["images"])
    assert {"val/return_nll", "val/kl", "eval/test/success_rate"} <= set(tags["scalars"])
    baseline = _fit((PICKUP_FIT, "configs/methods/rssm.yaml"), tmp_path, "rssm", stores,
                    "--trainer.callbacks=[]")
    common = ["--config", str(ROOT / "configs/tasks/pickup_cup/evaluate.yaml"), "--episodes", "2",
              "--rollout.env_kwargs", "{max_episode_steps: 3}",
              "--rollout.cache_dir", str(tmp_path / "cache")]
    for name, ckpt in (("plus", plus), ("rssm", baseline)):
        out = tmp_path / name / "evaluation.json"
        main(["evaluate", "--ckpt", str(ckpt), *common, "--out", str(out)])
        result = json.loads(out.read_text())
        assert result["quantile"] == 0.5
        _assert_the_outcomes_account_for_every_episode(result, limit=3)
    main(["cycle", "--ckpt", str(plus), "--env", PICKUP["test"],
          "--rollout.expert", "pickup_cup_script", "--levels", "2", "--attempts", "2",
          "--rollout.env_kwargs", "{max_episode_steps: 3}",
          "--rollout.cache_dir", str(tmp_path / "cache"), "--out", str(tmp_path / "cycle.json")])
    assert "succ_fail_within_level" in json.loads((tmp_path / "cycle.json").read_text())


@pytest.mark.slow
def test_the_masked_autoencoder_pretrains_through_the_cli_and_loads_as_the_rssms_encoder(
        mvmae_run):
    run, ckpt = mvmae_run
    tags = _tags(run)
    assert "val/masked_inputs_reconstructions" in tags["images"]
    assert {"train/loss", "val/loss", "val/front_from_others", "val/wrist_from_others",
            "val/masked_patches"} <= set(tags["scalars"])
    pretrained = MVMAEPretraining.load_from_checkpoint(ckpt).mae.state_dict()
    model = tiny_model(vision={"mvmae_checkpoint": str(ckpt)})
    encoder = model.obs_encoder
    assert isinstance(encoder, MAEFrameEncoder) and encoder.out_dim == 64 * 8
    for key, value in encoder.mae.state_dict().items():
        assert torch.equal(value, pretrained[key]), key
    assert not any(p.requires_grad for p in encoder.mae.parameters())
    finetuned = tiny_model(vision={"mvmae_checkpoint": str(ckpt), "mvmae_finetune": True})
    assert all(p.requires_grad for p in finetuned.parameters())
    with pytest.raises(ValueError, match="model.vision.keypoints are the conv encoder's"):
        tiny_model(vision={"mvmae_checkpoint": str(ckpt), "keypoints": 2})
    not_an_mae = run.parent / "rssm.ckpt"
    torch.save({"state_dict": tiny_model().state_dict(), "hyper_parameters": {}}, not_an_mae)
    with pytest.raises(ConfigError, match="holds no multi-view masked autoencoder"):
        tiny_model(vision={"mvmae_checkpoint": str(not_an_mae)})


@pytest.mark.parametrize("encoder", ["conv", "mvmae", "keypoints"])
@pytest.mark.slow
def test_the_rssm_fits_and_evaluates_through_the_cli_on_every_encoder(
        two_view_stores, mvmae_run, tmp_path, encoder):
    """The baseline's config (ARP-RSSM's differ in the return only), with colour jitter on
    the windows, on demos that also hold the wrist view the world model never reads; the
    keypoints overlay (the dev split's choice) adds the keypoints and the shifts."""
    overlay = {"conv": [], "keypoints": ["--config", str(ROOT / "configs/tasks/pickup_cup/"
                                                         "keypoints_encoder.yaml")],
               "mvmae": ["--config", str(ROOT / "configs/tasks/pickup_cup/mvmae_encoder.yaml"),
                         f"--model.init_args.vision.mvmae_checkpoint={mvmae_run[1]}"]}[encoder]
    ckpt = _fit((PICKUP_FIT, "configs/methods/rssm.yaml"), tmp_path, encoder, two_view_stores,
                "--trainer.callbacks=[]", *overlay)
    saved = torch.load(ckpt, map_location="cpu", weights_only=True)
    keypoints = 16 if encoder == "keypoints" else 0
    assert saved["hyper_parameters"]["vision"]["keypoints"] == keypoints
    # the store's actions and the data's windows, linked into the model
    assert saved["hyper_parameters"]["action_type"] == "continuous"
    assert saved["hyper_parameters"]["action_dim"] == 4
    assert saved["hyper_parameters"]["context_length"] == 8
    augment = saved["datamodule_hyper_parameters"]["augment"]
    assert augment.get("shift", 0) == (8 if keypoints else 0)
    images = _tags(tmp_path / "tensorboard" / encoder)["images"]
    assert "val/frames_reconstruction_open_loop" in images
    out = tmp_path / "evaluation.json"
    main(["evaluate", "--ckpt", str(ckpt), "--config",
          str(ROOT / "configs/tasks/pickup_cup/evaluate.yaml"), "--episodes", "2",
          "--rollout.env_kwargs", "{max_episode_steps: 3}",
          "--rollout.cache_dir", str(tmp_path / "cache"), "--out", str(out)])
    result = json.loads(out.read_text())
    assert result["quantile"] == 0.5
    _assert_the_outcomes_account_for_every_episode(result, limit=3)


@pytest.mark.slow
def test_maze_arp_rssm_fits_and_evaluates_through_the_cli(tmp_path):
    stores = _collect(tmp_path / "data", "arp/MazeI-train-v0", "maze_bfs", 2, 1)
    ckpt = _fit(("configs/tasks/maze_i/fit.yaml", "configs/methods/arp_rssm.yaml",
                 "configs/tasks/maze_i/arp_rssm.yaml"), tmp_path, "maze", stores,
                "--trainer.callbacks=[]", "--trainer.limit_train_batches=3",
                "--trainer.limit_val_batches=1", "--data.init_args.context_length=6")
    saved = torch.load(ckpt, map_location="cpu", weights_only=True)["hyper_parameters"]
    assert (saved["action_type"], saved["action_dim"], saved["context_length"]) == (
        "discrete", 15, 6)  # Maze's Discrete(15), linked from the store
    out = tmp_path / "evaluation.json"
    main(["evaluate", "--ckpt", str(ckpt), "--episodes", "2", "--rollout.env_kwargs",
          "{max_episode_steps: 5}", "--rollout.cache_dir", str(tmp_path / "cache"),
          "--out", str(out)])
    result = json.loads(out.read_text())
    for env in ("train", "test"):  # the cheese, Maze I's one object, ends an episode early
        failed = 1.0 - result[f"{env}/success_rate"]
        assert failed * 5 <= result[f"{env}/episode_length"] <= 5


def test_the_rssm_configs_differ_only_in_the_return_and_gaussian_latents_fit():
    """RSSM, ARP-RSSM and ARP-RSSM+ (Pick Up Cup's settings) share every model setting but the
    return's (a fair side by side), and all use the Gaussian latents and the action weight of
    issue 15, which the model builds and trains with."""
    def config(name):
        return yaml.safe_load((ROOT / "configs/methods" / name).read_text())

    names = ("arp_rssm.yaml", "arp_rssm_plus.yaml", "rssm.yaml")
    arp, plus, rssm = (config(n)["model"]["init_args"] for n in names)
    # the paper's colour jitter, the same for all three, without CoinRun's rotation
    jitter = [config(n)["data"]["init_args"]["augment"] for n in names]
    assert jitter[0] == jitter[1] == jitter[2] and jitter[0]["degrees"] == 0.0
    assert plus == arp
    without_return = {"rssm": ("return_embed",), "objective": ("return_weight",)}
    assert {**rssm, "conditioning": "return"} == {
        key: {k: v for k, v in value.items() if k not in without_return.get(key, ())}
        if isinstance(value, dict) else value for key, value in arp.items()}
    assert arp["rssm"]["latent"] == "gaussian" and arp["objective"]["action_weight"] > 1
    groups = arp["rssm"]["groups"]
    model = ARPRSSM(**{**arp, "rssm": {**arp["rssm"], **TINY["rssm"], "groups": groups},
                       "vision": {**arp["vision"], **TINY["vision"]}})
    assert model.rssm.kind == "gaussian" and model.rssm.stoch == groups
    loss, parts, _ = model.loss(window_batch())
    assert torch.isfinite(loss) and parts["kl"] >= arp["objective"]["free_nats"] - 1e-6


def test_spatial_softmax_finds_where_a_map_peaks():
    maps = torch.full((1, 2, 5, 7), -50.0)
    maps[0, 0, 0, 6] = 50.0  # top right
    maps[0, 1, 4, 0] = 50.0  # bottom left
    points = spatial_softmax(maps)
    assert torch.allclose(points, torch.tensor([[1.0, -1.0, -1.0, 1.0]]), atol=1e-4)


def test_keypoints_widen_the_frame_embedding_and_follow_the_object():
    encoder = ConvEncoder(depth=4, frame_stack=1, keypoints=3)
    frames = torch.zeros(2, 1, 64, 64, 3, dtype=torch.uint8)
    frames[0, 0, 10:14, 10:14] = 255
    frames[1, 0, 10:14, 40:44] = 255  # the same square further right
    out = encoder(frames)
    assert out.shape == (2, 32 * 4 + 6) and encoder.out_dim == 32 * 4 + 6
    model = tiny_model(vision={"keypoints": 3})
    assert model.obs_encoder.out_dim == 134
    assert ConvEncoder(4, 1).out_dim == 128
    assert not torch.equal(out[0, -6:], out[1, -6:])
