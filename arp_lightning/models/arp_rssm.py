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
s_t = (h_t, z_t) of :class:`~arp_lightning.models.rssm.RSSM`, a deterministic GRU state and a
stochastic latent; the KL is balanced and floored at free nats; the heads read [h_t, z_t].
``rssm.latent: gaussian`` gives z_t the diagonal Gaussian of PlaNet instead of DreamerV2's
categoricals. Pick Up Cup needs it: the categorical posterior of o_0 collapses to one
deterministic code (all softmaxes saturated, so no gradient reaches the encoder again) before
the heads learn to use the cup's position, while a Gaussian's pathwise gradient never
vanishes (configs/methods/arp_rssm.yaml).

The frames are encoded by DreamerV2's conv encoder, or, with ``vision.mvmae_checkpoint``,
through MV-MWM's multi-view masked autoencoder pretrained on the front and wrist cameras
(appendix D: the paper's world models, ARP-RSSM's and the baseline's, learn on that
representation of the front camera), frozen or fine-tuned; the decoder reconstructs o_t's
pixels either way (:mod:`arp_lightning.models.vision`).

A window of the :class:`~arp_lightning.data.datamodule.TrajectoryDataModule` starts from the
initial state (zeros) and no previous action, exactly as an episode does at deployment;
positions before the episode start (mask False) leave the state there. Windows at least as
long as the episodes (``context_length``) therefore always begin at o_0.

At deployment (:func:`arp_lightning.evaluation.rollout.rollout`) the model keeps its state
per environment across steps (:meth:`ARPRSSM.rollout_context`) and sees R_t updated with
the reward measured online, as ARP-DT does.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import lightning.pytorch as pl
import torch
import torch.nn.functional as F
from torch import nn

from arp_lightning.losses import (
    action_nll,
    arp_rssm_loss,
    kl_balanced,
    observation_nll,
    return_nll,
)
from arp_lightning.models.hyperparameters import as_group, save_plain_hyperparameters
from arp_lightning.models.policy import RolloutContext
from arp_lightning.models.rssm import RSSM, RSSMSizes
from arp_lightning.models.rssm_figures import log_predictions
from arp_lightning.models.schedule import Optimization, adamw_warmup_cosine
from arp_lightning.models.vision import (
    FRAME_SIZE,
    ConvDecoder,
    Vision,
    frame_encoder,
    frame_targets,
)

# DreamerV2's world-model optimizer (DMC), with a linear warmup; sizes scaled down for CPUs
WORLD_MODEL_OPTIMIZATION = Optimization(lr=3e-4, weight_decay=0.0, warmup_steps=100)
RSSM_SIZES, CONV_VISION = RSSMSizes(), Vision()


@dataclass(frozen=True)
class Objective:
    """The weights of the world model's loss (:func:`~arp_lightning.losses.arp_rssm_loss`)
    and its KL (:func:`~arp_lightning.losses.kl_balanced`).

    Args:
        beta: the weight of the KL term.
        kl_balance: DreamerV2's KL balancing (0.8): the share of the KL's gradient that
            moves the prior toward the posterior.
        free_nats: DreamerV2's floor of the KL (1.0).
        return_weight, action_weight: the weights of the return and action NLLs (paper: 1).
    """

    beta: float = 1.0
    kl_balance: float = 0.8
    free_nats: float = 1.0
    return_weight: float = 1.0
    action_weight: float = 1.0


def mlp(n_in: int, hidden: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ELU(), nn.Linear(hidden, hidden), nn.ELU(),
                         nn.Linear(hidden, n_out))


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
            mean per dim) or ``discrete`` (a Discrete space: logits, cross entropy); under
            ``arp fit``, the training store's (linked from the data).
        action_dim: the Box's size, or the number of discrete actions (linked likewise).
        conditioning: ``return`` (the posterior sees R_t; a return decoder) or ``none``.
        context_length: window length K of the training sequences (under ``arp fit``:
            ``data.context_length``).
        frame_stack: frames stacked into one observation (``data.frame_stack``; 1 in Dreamer).
        rssm: the state's sizes and latent (:class:`~arp_lightning.models.rssm.RSSMSizes`).
        vision: the frames' encoder and decoder (:class:`~arp_lightning.models.vision.Vision`).
        objective: the loss's weights and KL (:class:`Objective`).
        optim: AdamW with linear warmup and cosine decay
            (:class:`~arp_lightning.models.schedule.Optimization`).
        sample_actions: sample discrete actions at deployment (else argmax); continuous
            actions are the predicted mean, clipped to [-1, 1].
    """

    def __init__(
        self,
        action_type: Literal["continuous", "discrete"] = "continuous",
        action_dim: int = 4,
        conditioning: Literal["return", "none"] = "return",
        context_length: int = 8,
        frame_stack: int = 1,
        rssm: RSSMSizes = RSSM_SIZES,
        vision: Vision = CONV_VISION,
        objective: Objective = Objective(),
        optim: Optimization = WORLD_MODEL_OPTIMIZATION,
        sample_actions: bool = True,
    ) -> None:
        super().__init__()
        save_plain_hyperparameters(self)
        if action_type not in ("continuous", "discrete"):
            raise ValueError(
                f"model.action_type must be 'continuous' or 'discrete', got '{action_type}'")
        if conditioning not in ("return", "none"):
            raise ValueError(f"model.conditioning must be 'return' or 'none', got '{conditioning}'")
        for name, value in (("action_dim", action_dim), ("context_length", context_length),
                            ("frame_stack", frame_stack)):
            if value < 1:
                raise ValueError(f"model.{name} must be at least 1, got {value}")
        sizes, vision = as_group(RSSMSizes, rssm), as_group(Vision, vision)
        self.objective, self.optim = as_group(Objective, objective), as_group(Optimization, optim)
        with_return = conditioning == "return"
        self.obs_encoder = frame_encoder(vision, frame_stack)
        self.embed_return = nn.Linear(1, sizes.return_embed) if with_return else None
        self.rssm = RSSM(action_dim, self.obs_encoder.out_dim,
                         sizes.return_embed if with_return else 0, sizes)
        features = self.rssm.feature_dim
        self.decoder = ConvDecoder(features, vision.depth)
        self.return_head = mlp(features, sizes.hidden, 1) if with_return else None
        self.policy_head = mlp(features, sizes.hidden, action_dim)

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
        """embed(R_t) [..., rssm.return_embed] for the posterior; None without conditioning."""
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
        o = self.objective
        loss, parts = arp_rssm_loss(
            observation, returns, action_nll(out["action"], batch["target_actions"], mask),
            kl_balanced(out["posterior_logits"], out["prior_logits"], mask, o.kl_balance,
                        o.free_nats, self.rssm.kind, self.rssm.min_std),
            o.beta, o.return_weight, o.action_weight,
        )
        return loss, parts, out

    # --- Lightning hooks ---------------------------------------------------------------
    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None) if self._trainer else None
        if dm is None:
            return
        if dm.hparams.features is not None:
            raise ValueError("data.features must be null: ARP-RSSM encodes and reconstructs the "
                             "frames themselves")
        if self.hparams.conditioning == "return" and dm.hparams.label is None:
            raise ValueError("model.conditioning 'return' needs data.label (a return label)")
        shape = tuple(dm.train_store.frame_shape)
        if shape != (FRAME_SIZE, FRAME_SIZE, 3):
            raise ValueError(f"data.train: {dm.hparams.train} has {shape} frames; ARP-RSSM's "
                             f"encoders and decoder take ({FRAME_SIZE}, {FRAME_SIZE}, 3) "
                             f"(collect with env_kwargs frame_size: {FRAME_SIZE})")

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
        return adamw_warmup_cosine(self, self.optim)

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
