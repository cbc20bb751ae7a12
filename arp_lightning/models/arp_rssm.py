"""ARP-RSSM and the MV-MWM-like RSSM baseline (paper, appendix A, "RSSM-based policy").

A recurrent state-space model (RSSM; Hafner et al., 2019) whose posterior also sees the
multimodal return-to-go R_t:

    encoder (posterior)  s_t ~ q(s_t | s_{t-1}, a_{t-1}, o_t, R_t)
    dynamics (prior)     s_t ~ p(s_t | s_{t-1}, a_{t-1})
    decoders             o_t ~ p(o_t | s_t),  R_t ~ p(R_t | s_t)
    policy               a_t ~ p(a_t | s_t)

trained with sum_t [-ln p(o_t | s_t) - ln p(R_t | s_t) - ln p(a*_t | s_t) + beta KL(q || p)]
(:func:`arp_lightning.losses.arp_rssm_loss`). ``conditioning: none`` is the baseline: the
posterior does not see R_t and there is no return decoder.

We follow DreamerV2 (Hafner et al., 2021) for the parts the paper leaves open: the state
s_t = (h_t, z_t) is a deterministic GRU state h_t = GRU(h_{t-1}, [z_{t-1}, a_{t-1}]) and a
stochastic latent z_t of ``groups`` categoricals with ``classes`` classes each, sampled with
straight-through gradients in training and taken at its mode in eval mode (deployment);
the KL is balanced and floored at free nats; the conv encoder and transposed-conv decoder
are DreamerV2's on 64x64 frames (pixels scaled to [-0.5, 0.5]); the heads read [h_t, z_t].
``latent: gaussian`` instead gives z_t the diagonal Gaussian of the RSSM paper the appendix
cites (PlaNet, Hafner et al., 2019; std = softplus + a floor, as in DreamerV1), sampled with
the reparameterization trick in training and taken at its mean in eval mode. Pick Up Cup
needs it: the categorical posterior of o_0 collapses to one deterministic code (all softmaxes
saturated, so no gradient reaches the encoder again) before the heads learn to use the cup's
position, while a Gaussian's pathwise gradient never vanishes (configs/pickup_cup/arp_rssm.yaml).

The frames are encoded by the conv encoder, or, with ``mvmae_checkpoint``, through MV-MWM's
multi-view masked autoencoder pretrained on the front and wrist cameras
(:class:`~arp_lightning.models.mvmae.MAEFrameEncoder`; appendix D: the paper's world models,
ARP-RSSM's and the baseline's, learn on that representation of the front camera), frozen or
fine-tuned; the decoder reconstructs o_t's pixels either way.

A window of the :class:`~arp_lightning.data.datamodule.TrajectoryDataModule` starts from the
initial state (zeros) and no previous action, exactly as an episode does at deployment;
positions before the episode start (mask False) leave the state there. Windows at least as
long as the episodes (``context_length``) therefore always begin at o_0.

At deployment (:func:`arp_lightning.evaluation.rollout.rollout`) the model keeps its state
per environment across steps (:meth:`ARPRSSM.rollout_context`) and sees R_t updated with
the reward measured online, as ARP-DT does.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import lightning.pytorch as pl
import torch
import torch.nn.functional as F
from torch import nn

from arp_lightning.losses import (
    action_nll,
    arp_rssm_loss,
    gaussian_parameters,
    kl_balanced,
    observation_nll,
    return_nll,
)
from arp_lightning.models.mvmae import MAEFrameEncoder, load_mvmae
from arp_lightning.models.policy import RolloutContext
from arp_lightning.models.rssm_figures import log_predictions
from arp_lightning.models.schedule import adamw_warmup_cosine

FRAME_SIZE = 64


def spatial_softmax(maps: torch.Tensor) -> torch.Tensor:
    """Feature maps [N, K, H, W] -> the expected (x, y) of each map's softmax over its
    positions, [N, 2K] in [-1, 1] (Levine et al. 2016, "End-to-End Training of Deep
    Visuomotor Policies", section 4.1; the temperature is the caller's scaling of ``maps``):
    where in the frame each feature is, as numbers that move linearly with what they find."""
    n, k, h, w = maps.shape
    attention = maps.flatten(2).softmax(-1).view(n, k, h, w)
    xs = torch.linspace(-1.0, 1.0, w, device=maps.device)
    ys = torch.linspace(-1.0, 1.0, h, device=maps.device)
    return torch.cat([(attention.sum(2) * xs).sum(-1), (attention.sum(3) * ys).sum(-1)], -1)


class ConvEncoder(nn.Module):
    """DreamerV2's image encoder: four 4x4 stride-2 convolutions (depth d, 2d, 4d, 8d) on
    S stacked 64x64 RGB frames ``[N, S, 64, 64, 3]`` uint8 -> ``[N, 32 d]``; with
    ``keypoints`` K > 0, K spatial-softmax keypoints of the second layer's 14x14 maps are
    appended (``[N, 32 d + 2 K]``)."""

    input_key = "frames"
    KEYPOINT_LAYER = 3  # index in ``net`` of the second convolution's activation

    def __init__(self, depth: int, frame_stack: int, keypoints: int = 0) -> None:
        super().__init__()
        channels = [3 * frame_stack, depth, 2 * depth, 4 * depth, 8 * depth]
        layers = []
        for c_in, c_out in zip(channels[:-1], channels[1:], strict=True):
            layers += [nn.Conv2d(c_in, c_out, 4, stride=2), nn.ELU()]
        self.net = nn.Sequential(*layers, nn.Flatten())
        self.keypoint_maps = nn.Conv2d(2 * depth, keypoints, 1) if keypoints else None
        # the softmax's learned inverse temperature (log), started sharp: at 1 the maps of
        # a fresh conv are nearly flat and every keypoint sits at the frame's centre
        self.keypoint_log_sharpness = (nn.Parameter(torch.full((keypoints, 1, 1), math.log(10.0)))
                                       if keypoints else None)
        self.out_dim = 32 * depth + 2 * keypoints

    def frame_inputs(self, frames: torch.Tensor) -> torch.Tensor:
        """The per-frame input of a uint8 frame is the frame itself."""
        return frames

    def forward(self, stacked: torch.Tensor) -> torch.Tensor:
        n, s, h, w, c = stacked.shape
        x = stacked.permute(0, 1, 4, 2, 3).reshape(n, s * c, h, w).float() / 255.0 - 0.5
        if self.keypoint_maps is None:
            return self.net(x)
        for i, layer in enumerate(self.net):
            x = layer(x)
            if i == self.KEYPOINT_LAYER:
                points = spatial_softmax(self.keypoint_maps(x)
                                         * self.keypoint_log_sharpness.exp())
        return torch.cat([x, points], -1)


class ConvDecoder(nn.Module):
    """DreamerV2's image decoder: features -> the mean of o_t, ``[N, 3, 64, 64]`` on the
    encoder's pixel scale [-0.5, 0.5]."""

    def __init__(self, feature_dim: int, depth: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(feature_dim, 32 * depth), nn.Unflatten(1, (32 * depth, 1, 1)),
            nn.ConvTranspose2d(32 * depth, 4 * depth, 5, stride=2), nn.ELU(),
            nn.ConvTranspose2d(4 * depth, 2 * depth, 5, stride=2), nn.ELU(),
            nn.ConvTranspose2d(2 * depth, depth, 6, stride=2), nn.ELU(),
            nn.ConvTranspose2d(depth, 3, 6, stride=2),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.net(features)


def frame_encoder(depth: int, frame_stack: int, keypoints: int, mvmae_checkpoint: str | None,
                  mvmae_finetune: bool, mvmae_token_dim: int) -> ConvEncoder | MAEFrameEncoder:
    """The conv encoder, or the pretrained multi-view autoencoder's when a checkpoint is
    named (see :class:`ARPRSSM`'s arguments)."""
    if mvmae_checkpoint is None:
        return ConvEncoder(depth, frame_stack, keypoints)
    if keypoints:
        raise ValueError("model.keypoints are the conv encoder's; set them to 0 with "
                         "model.mvmae_checkpoint")
    return MAEFrameEncoder(load_mvmae(mvmae_checkpoint), frame_stack, mvmae_token_dim,
                           mvmae_finetune)


def frame_targets(frames: torch.Tensor) -> torch.Tensor:
    """uint8 frames [..., H, W, 3] as decoder targets [..., 3, H, W] in [-0.5, 0.5]."""
    return frames.movedim(-1, -3).float() / 255.0 - 0.5


def mlp(n_in: int, hidden: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ELU(), nn.Linear(hidden, hidden), nn.ELU(),
                         nn.Linear(hidden, n_out))


class RSSM(nn.Module):
    """The recurrent state-space model: one :meth:`step` per time step, :meth:`observe` over
    windows. The state is ``(h, z)``: h [B, deter], z [B, stoch]: ``groups`` one-hots of
    ``classes`` (categorical, stoch = groups * classes) or ``groups`` Gaussian dims (gaussian).

    The posterior and prior "logits" are the distributions' parameters [B, groups, classes]
    (categorical) or [B, groups, 2] (gaussian: the mean and the pre-softplus std)."""

    def __init__(self, action_dim: int, embed_dim: int, condition_dim: int, deter: int,
                 groups: int, classes: int, hidden: int,
                 latent: Literal["categorical", "gaussian"] = "categorical",
                 min_std: float = 0.1) -> None:
        super().__init__()
        if latent not in ("categorical", "gaussian"):
            raise ValueError(f"model.latent must be 'categorical' or 'gaussian', got '{latent}'")
        self.groups, self.classes, self.deter = groups, classes, deter
        self.kind, self.min_std = latent, min_std
        self.stats = classes if latent == "categorical" else 2
        self.stoch = groups * classes if latent == "categorical" else groups
        out = groups * self.stats
        self.input = nn.Sequential(nn.Linear(self.stoch + action_dim, hidden), nn.ELU())
        self.gru = nn.GRUCell(hidden, deter)
        self.prior = nn.Sequential(nn.Linear(deter, hidden), nn.ELU(), nn.Linear(hidden, out))
        self.posterior = nn.Sequential(
            nn.Linear(deter + embed_dim + condition_dim, hidden), nn.ELU(), nn.Linear(hidden, out)
        )

    @property
    def feature_dim(self) -> int:
        return self.deter + self.stoch

    def initial(self, batch: int, device: torch.device | str) -> tuple[torch.Tensor, torch.Tensor]:
        return (torch.zeros(batch, self.deter, device=device),
                torch.zeros(batch, self.stoch, device=device))

    def latent(self, logits: torch.Tensor) -> torch.Tensor:
        """z from logits [B, groups, classes]: a straight-through one-hot sample in training,
        the mode in eval mode; flattened to [B, groups * classes]. Gaussian parameters
        [B, groups, 2]: mean + std * noise in training (reparameterized), the mean in eval."""
        if self.kind == "gaussian":
            mean, std = gaussian_parameters(logits, self.min_std)
            return mean + std * torch.randn_like(std) if self.training else mean
        if self.training:
            probs = logits.softmax(-1)
            index = torch.distributions.Categorical(probs=probs).sample()
            sample = F.one_hot(index, self.classes).to(probs) + probs - probs.detach()
        else:
            sample = F.one_hot(logits.argmax(-1), self.classes).to(logits)
        return sample.flatten(1)

    def step(
        self, h: torch.Tensor, z: torch.Tensor, action: torch.Tensor, embedding: torch.Tensor,
        condition: torch.Tensor | None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """h_t = GRU(h_{t-1}, [z_{t-1}, a_{t-1}]); the prior's logits from h_t and the
        posterior's from [h_t, embed(o_t), embed(R_t)] (without R_t when ``condition`` is
        None). Returns h_t and the posterior and prior logits [B, groups, classes] (gaussian:
        [B, groups, 2])."""
        h = self.gru(self.input(torch.cat([z, action], -1)), h)
        shape = (len(h), self.groups, self.stats)
        seen = [h, embedding] if condition is None else [h, embedding, condition]
        return h, self.posterior(torch.cat(seen, -1)).view(shape), self.prior(h).view(shape)

    def observe(
        self, embeddings: torch.Tensor, conditions: torch.Tensor | None, actions: torch.Tensor,
        mask: torch.Tensor, posterior: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """Run the model over windows: embeddings [B, K, E], conditions [B, K, C] or None,
        actions [B, K, A] (a_t, fed to step t + 1), mask [B, K]. Steps where ``posterior``
        [B, K] is False take z_t from the prior instead: open-loop prediction.

        Returns ``features`` [B, K, F] (= [h_t, z_t]) and the ``posterior_logits`` and
        ``prior_logits`` [B, K, groups, classes].
        """
        b, k = mask.shape
        h0, z0 = self.initial(b, embeddings.device)
        h, z, previous = h0, z0, torch.zeros_like(actions[:, 0])
        out = {"features": [], "posterior_logits": [], "prior_logits": []}
        for t in range(k):
            condition = None if conditions is None else conditions[:, t]
            h_t, post, prior = self.step(h, z, previous, embeddings[:, t], condition)
            z_t = self.latent(post)
            if posterior is not None:
                z_t = torch.where(posterior[:, t, None], z_t, self.latent(prior))
            keep = mask[:, t, None]
            h, z = torch.where(keep, h_t, h0), torch.where(keep, z_t, z0)
            previous = torch.where(keep, actions[:, t], torch.zeros_like(previous))
            for key, value in (("features", torch.cat([h, z], -1)), ("posterior_logits", post),
                               ("prior_logits", prior)):
                out[key].append(value)
        return {key: torch.stack(values, 1) for key, values in out.items()}


class RecurrentRolloutContext(RolloutContext):
    """ARP-RSSM's per-batch rollout state: the stacked frames of :class:`RolloutContext`
    plus the RSSM state (h, z) of every env and its previous action, carried across steps."""

    def __init__(self, policy: ARPRSSM, batch: int) -> None:
        super().__init__(batch, 1, policy.hparams.frame_stack, policy.device)
        self.actions = policy.initial_actions(batch)  # a_t, written by the rollout after acting
        self.state = policy.rssm.initial(batch, policy.device)

    def push_step(self, embedding: torch.Tensor, current_return: torch.Tensor, t: int) -> None:
        self.previous_action = self.actions[:, -1].clone()  # a_{t-1}; the slot is cleared next
        super().push_step(embedding, current_return, t)

    def act(self, policy: ARPRSSM, generator: torch.Generator | None = None):
        actions, hidden, self.state = policy.act_step(
            self.state, self.previous_action, self.embeddings[:, -1], self.returns[:, -1],
            generator,
        )
        return actions, hidden


class ARPRSSM(pl.LightningModule):
    """ARP-RSSM (``conditioning: return``) and the RSSM baseline (``conditioning: none``).

    Args:
        action_type: ``continuous`` (a Box: the Pick Up Cup keypoints and gripper, a Gaussian
            mean per dim) or ``discrete`` (a Discrete space: logits, cross entropy).
        action_dim: the Box's size, or the number of discrete actions.
        conditioning: ``return`` (the posterior sees R_t; a return decoder) or ``none``.
        context_length: window length K of the training sequences (``data.context_length``).
        frame_stack: frames stacked into one observation (``data.frame_stack``; 1 in Dreamer).
        depth: conv width d (DreamerV2: 48); deter: GRU state size (DreamerV2: 600);
        groups, classes: the categorical latent (DreamerV2: 32 x 32); hidden: MLP width.
        latent: ``categorical`` (DreamerV2) or ``gaussian`` (PlaNet: ``groups`` Gaussian dims,
            ``classes`` unused); min_std: the Gaussian's std floor (DreamerV1: 0.1).
        return_embed: width of the R_t embedding the posterior reads.
        beta: KL weight; kl_balance, free_nats: DreamerV2's 0.8 and 1.0.
        return_weight, action_weight: weights of the return and action NLLs (paper: 1).
        lr, weight_decay, warmup_steps: AdamW with linear warmup and cosine decay.
        sample_actions: sample discrete actions at deployment (else argmax); continuous
            actions are the predicted mean, clipped to [-1, 1].
        keypoints: spatial-softmax keypoints appended to the frame embedding (0: none, as
            Dreamer); image coordinates that a policy can extrapolate from where a flat
            conv embedding cannot (a cup in an unseen part of the table).
        mvmae_checkpoint: a checkpoint of the multi-view masked autoencoder
            (``arp fit --config configs/pickup_cup/mvmae.yaml``) to encode the frames with
            instead of the conv encoder (null: the conv encoder); it is read again whenever
            the model is built, so it must stay where it is.
        mvmae_finetune: train the autoencoder with the world model's loss (else frozen, as
            MV-MWM's representations are).
        mvmae_token_dim: the width each of its patch tokens is projected to.
    """

    def __init__(
        self,
        action_type: Literal["continuous", "discrete"] = "continuous",
        action_dim: int = 4,
        conditioning: Literal["return", "none"] = "return",
        context_length: int = 8,
        frame_stack: int = 1,
        depth: int = 32,
        deter: int = 256,
        groups: int = 16,
        classes: int = 16,
        hidden: int = 256,
        return_embed: int = 32,
        beta: float = 1.0,
        kl_balance: float = 0.8,
        free_nats: float = 1.0,
        return_weight: float = 1.0,
        action_weight: float = 1.0,
        lr: float = 3e-4,
        weight_decay: float = 0.0,
        warmup_steps: int = 100,
        sample_actions: bool = True,
        latent: Literal["categorical", "gaussian"] = "categorical",
        min_std: float = 0.1,
        keypoints: int = 0,
        mvmae_checkpoint: str | None = None,
        mvmae_finetune: bool = False,
        mvmae_token_dim: int = 8,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        if action_type not in ("continuous", "discrete"):
            raise ValueError(
                f"model.action_type must be 'continuous' or 'discrete', got '{action_type}'")
        if conditioning not in ("return", "none"):
            raise ValueError(f"model.conditioning must be 'return' or 'none', got '{conditioning}'")
        for name, value in (("action_dim", action_dim), ("context_length", context_length),
                            ("frame_stack", frame_stack)):
            if value < 1:
                raise ValueError(f"model.{name} must be at least 1, got {value}")
        with_return = conditioning == "return"
        self.obs_encoder = frame_encoder(depth, frame_stack, keypoints, mvmae_checkpoint,
                                         mvmae_finetune, mvmae_token_dim)
        self.embed_return = nn.Linear(1, return_embed) if with_return else None
        self.rssm = RSSM(action_dim, self.obs_encoder.out_dim, return_embed if with_return else 0,
                         deter, groups, classes, hidden, latent, min_std)
        features = self.rssm.feature_dim
        self.decoder = ConvDecoder(features, depth)
        self.return_head = mlp(features, hidden, 1) if with_return else None
        self.policy_head = mlp(features, hidden, action_dim)

    # --- the network -------------------------------------------------------------------
    @property
    def continuous(self) -> bool:
        return self.hparams.action_type == "continuous"

    def embed_observations(
        self, observations: torch.Tensor, goal_embedding: torch.Tensor | None = None
    ) -> torch.Tensor:
        """[B, K, S, 64, 64, 3] stacked frames -> [B, K, E]; the RSSM is not goal-conditioned,
        so ``goal_embedding`` (the rollout's argument for ARP-DT) is always None."""
        b, k = observations.shape[:2]
        return self.obs_encoder(observations.flatten(0, 1)).reshape(b, k, -1)

    def conditions(self, returns: torch.Tensor) -> torch.Tensor | None:
        """embed(R_t) [..., return_embed] for the posterior; None without conditioning."""
        return None if self.embed_return is None else self.embed_return(returns.float()[..., None])

    def action_inputs(self, actions: torch.Tensor) -> torch.Tensor:
        """a_t as the RSSM's input: the float vector, or a one-hot of a discrete id."""
        if self.continuous:
            return actions.float()
        return F.one_hot(actions.long().clamp(min=0), self.hparams.action_dim).float()

    def forward(
        self, frames: torch.Tensor, returns: torch.Tensor, actions: torch.Tensor,
        mask: torch.Tensor, posterior: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """Windows of stacked frames [B, K, S, H, W, 3], returns R_t [B, K], expert actions
        and mask [B, K] -> the RSSM's outputs (:meth:`RSSM.observe`) plus the policy's action
        logits or means ``action`` [B, K, A] and ``return_pred`` [B, K] (or absent)."""
        embeddings = frames.new_zeros((*mask.shape, self.obs_encoder.out_dim), dtype=torch.float)
        embeddings[mask] = self.obs_encoder(frames[mask])  # padded steps are never read
        out = self.rssm.observe(embeddings, self.conditions(returns),
                                self.action_inputs(actions), mask, posterior)
        out["action"] = self.policy_head(out["features"])
        if self.return_head is not None:
            out["return_pred"] = self.return_head(out["features"]).squeeze(-1)
        return out

    def loss(self, batch: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, dict, dict]:
        mask = batch["mask"]
        out = self(batch["frames"], batch["returns"], batch["actions"], mask)
        reconstruction = self.decoder(out["features"][mask])
        target = frame_targets(batch["frames"][:, :, -1][mask])  # o_t: the last stacked frame
        observation = observation_nll(reconstruction, target)
        returns = (return_nll(out["return_pred"], batch["returns"].float(), mask)
                   if "return_pred" in out else None)
        h = self.hparams
        loss, parts = arp_rssm_loss(
            observation, returns, action_nll(out["action"], batch["target_actions"], mask),
            kl_balanced(out["posterior_logits"], out["prior_logits"], mask, h.kl_balance,
                        h.free_nats, self.rssm.kind, self.rssm.min_std),
            h.beta, h.return_weight, h.action_weight,
        )
        return loss, parts, out

    # --- Lightning hooks ---------------------------------------------------------------
    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None) if self._trainer else None
        if dm is None:
            return
        h = self.hparams
        for key in ("context_length", "frame_stack"):
            if dm.hparams[key] != h[key]:
                raise ValueError(
                    f"data.{key} ({dm.hparams[key]}) must equal model.{key} ({h[key]})")
        if dm.hparams.features is not None:
            raise ValueError("data.features must be null: ARP-RSSM encodes and reconstructs the "
                             "frames themselves")
        if h.conditioning == "return" and dm.hparams.label is None:
            raise ValueError("model.conditioning 'return' needs data.label (a return label)")
        store = dm.train_store
        if tuple(store.frame_shape) != (FRAME_SIZE, FRAME_SIZE, 3):
            raise ValueError(f"data.train: {dm.hparams.train} has {tuple(store.frame_shape)} "
                             f"frames; ARP-RSSM's encoders and decoder take ({FRAME_SIZE}, "
                             f"{FRAME_SIZE}, 3) (collect with env_kwargs frame_size: {FRAME_SIZE})")
        space = store.action_space
        if self.continuous:
            fits = getattr(space, "shape", None) == (h.action_dim,) and space.dtype.kind == "f"
        else:
            fits = getattr(space, "n", None) == h.action_dim
        if not fits:
            wanted = f"Box({h.action_dim},)" if self.continuous else f"Discrete({h.action_dim})"
            raise ValueError(f"data.train: {dm.hparams.train} has actions {space}, but the "
                             f"model predicts {wanted} (model.action_type, model.action_dim)")

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        loss, parts, _ = self.loss(batch)
        size = int(batch["mask"].sum())
        self.log("train/loss", loss, prog_bar=True, batch_size=size)
        self.log_dict({f"train/{k}": v for k, v in parts.items()}, batch_size=size)
        return loss

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        loss, parts, out = self.loss(batch)
        size = int(batch["mask"].sum())
        self.log("val/loss", loss, prog_bar=True, batch_size=size)
        self.log_dict({f"val/{k}": v for k, v in parts.items()}, batch_size=size)
        writer = getattr(self.logger, "experiment", None)
        if batch_idx == 0 and self.trainer.is_global_zero and hasattr(writer, "add_image"):
            log_predictions(self, writer, batch, out, self.global_step)

    def configure_optimizers(self) -> dict[str, Any]:
        h = self.hparams
        return adamw_warmup_cosine(self, h.lr, h.weight_decay, h.warmup_steps)

    # --- acting ------------------------------------------------------------------------
    def initial_actions(self, batch: int) -> torch.Tensor:
        """No previous action, [B, 1, A] floats or [B, 1] ids (the rollout's action slot)."""
        if self.continuous:
            return torch.zeros(batch, 1, self.hparams.action_dim, device=self.device)
        return torch.zeros(batch, 1, dtype=torch.long, device=self.device)

    def rollout_context(self, batch: int) -> RecurrentRolloutContext:
        """The per-batch state the rollout keeps for this policy (see the rollout's protocol)."""
        return RecurrentRolloutContext(self, batch)

    @torch.no_grad()
    def act_step(
        self,
        state: tuple[torch.Tensor, torch.Tensor],
        previous_action: torch.Tensor,
        embedding: torch.Tensor,
        current_return: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """One deployment step for a batch: the posterior s_t from (h, z) = s_{t-1}, a_{t-1},
        embed(o_t) [B, E] and R_t [B]; returns the actions (on the CPU: [B, A] floats or [B]
        ids), the state's features [h_t, z_t] [B, F] and s_t."""
        h, z = state
        h, post, _ = self.rssm.step(h, z, self.action_inputs(previous_action), embedding,
                                    self.conditions(current_return))
        z = self.rssm.latent(post)
        features = torch.cat([h, z], -1)
        out = self.policy_head(features).float().cpu()
        if self.continuous:
            actions = out.clamp(-1.0, 1.0)
        elif self.hparams.sample_actions:
            actions = torch.multinomial(out.softmax(-1), 1, generator=generator)[:, 0]
        else:
            actions = out.argmax(-1)
        return actions, features, (h, z)
