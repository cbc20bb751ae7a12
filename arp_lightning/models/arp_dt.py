"""ARP-DT and its baselines on one causal-transformer backbone (paper, appendix A and B).

Per step t the sequence holds the tokens (o_t, c_t, a_t), where the conditioning token
c_t is chosen by ``conditioning``:

- ``return``: the multimodal return-to-go R_t (ARP-DT; GC-DT with a goal-image label);
- ``text``: a static embedding of the instruction (InstructRL-style);
- ``none``: no c_t token (BC).

``goal_conditioned`` adds the goal frame's features to every observation token
(GC-InstructRL). The action head reads the hidden state of c_t (of o_t without
conditioning), so a_t sees o_<=t, c_<=t, a_<t; the return head reads the hidden state of
o_t, so R_hat_t sees everything before R_t.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import lightning.pytorch as pl
import torch
import torch.nn.functional as F
from torch import nn
from torchmetrics import MeanMetric
from torchmetrics.classification import MulticlassAccuracy

from arp_lightning.losses import arp_dt_loss
from arp_lightning.models.hyperparameters import as_group, save_plain_hyperparameters
from arp_lightning.models.schedule import Optimization, adamw_warmup_cosine
from arp_lightning.registry import POLICIES

Conditioning = Literal["return", "text", "none"]
PAPER_OPTIMIZATION = Optimization(lr=5e-4, weight_decay=5e-5, warmup_steps=100)  # appendix A


@dataclass(frozen=True)
class TransformerShape:
    """The causal transformer (appendix A: 2 layers, 4 heads, width 128).

    Args:
        width: the width of every token embedding.
        layers: transformer blocks.
        heads: attention heads per block (they divide ``width``).
        dropout: on the token embeddings, the attention weights and the MLPs.
        max_timestep: the largest t the timestep embedding tells apart (later steps share it).
        timestep_embedding: add the Decision Transformer's learned embedding of t to every
            token; on the Procgen-like tasks it lets the policy fit p(a_t | t) instead of
            reading the frame (measured: bench/RESULTS.md), so their configs turn it off.
    """

    width: int = 128
    layers: int = 2
    heads: int = 4
    dropout: float = 0.1
    max_timestep: int = 500
    timestep_embedding: bool = True


@dataclass(frozen=True)
class ReturnLoss:
    """The return-prediction loss and the scale of R_t in the model (appendix A; the
    ablation of Table 7 sets ``weight`` to 0).

    Args:
        weight: lambda, the weight of the return-prediction MSE (0.001 Maze, 0.01 CoinRun);
            0 removes the return head.
        scale: returns enter the model, and the head predicts them, divided by it.
        embedding_bias: the linear embedding of R_t has a bias (the Decision Transformer's);
            the official ARP code's has none, so R_t = 0 embeds as the zero vector.
    """

    weight: float = 0.001
    scale: float = 1.0
    embedding_bias: bool = True


class CausalSelfAttention(nn.Module):
    def __init__(self, width: int, heads: int, dropout: float) -> None:
        super().__init__()
        if width % heads:
            raise ValueError(f"model.transformer.width ({width}) must be divisible by "
                             f"model.transformer.heads ({heads})")
        self.heads, self.dropout = heads, dropout
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)

    def forward(self, x: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        b, n, w = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.heads, w // self.heads).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(
            q, k, v, attn_mask=allowed[:, None], dropout_p=self.dropout if self.training else 0.0
        )
        return self.proj(out.transpose(1, 2).reshape(b, n, w))


class Block(nn.Module):
    """A pre-norm GPT block."""

    def __init__(self, width: int, heads: int, dropout: float) -> None:
        super().__init__()
        self.ln1, self.ln2 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.attn = CausalSelfAttention(width, heads, dropout)
        self.mlp = nn.Sequential(
            nn.Linear(width, 4 * width), nn.GELU(), nn.Linear(4 * width, width), nn.Dropout(dropout)
        )

    def forward(self, x: torch.Tensor, allowed: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.ln1(x), allowed)
        return x + self.mlp(self.ln2(x))


def causal_attention_mask(token_valid: torch.Tensor) -> torch.Tensor:
    """[B, L] -> [B, L, L] bool: a token attends to earlier valid tokens and to itself.

    Letting padded tokens see themselves keeps their softmax finite; no valid token ever
    attends to a padded one.
    """
    n = token_valid.shape[1]
    causal = torch.ones(n, n, dtype=torch.bool, device=token_valid.device).tril()
    eye = torch.eye(n, dtype=torch.bool, device=token_valid.device)
    return causal & (token_valid[:, None, :] | eye)


class ARPDecisionTransformer(pl.LightningModule):
    """The return-conditioned policy pi(a_t | o_<=t, R_<=t, a_<t) and its baselines.

    Args:
        obs_encoder: a ``POLICIES`` spec (``{name: impala_cnn}`` or ``{name:
            frozen_features, encoder: {...}}``).
        num_actions: the size of the discrete action space (under ``arp fit``: the training
            store's, linked from the data).
        conditioning: the c_t token (see the module's docstring).
        goal_conditioned: add the goal frame's features to every observation token (under
            ``arp fit``: ``data.goal``).
        instruction, text_encoder: the static instruction embedding of ``conditioning: text``.
        context_length, frame_stack: K steps per window, S frames per observation (under
            ``arp fit``: the data's).
        transformer, return_loss, optim: see :class:`TransformerShape`, :class:`ReturnLoss`
            and :class:`~arp_lightning.models.schedule.Optimization`.
        sample_actions: sample actions at deployment (else the argmax).
    """

    def __init__(
        self,
        obs_encoder: Mapping[str, Any],
        num_actions: int = 15,
        conditioning: Conditioning = "return",
        goal_conditioned: bool = False,
        instruction: str | None = None,
        text_encoder: Mapping[str, Any] | None = None,
        context_length: int = 4,
        frame_stack: int = 1,
        transformer: TransformerShape = TransformerShape(),
        return_loss: ReturnLoss = ReturnLoss(),
        optim: Optimization = PAPER_OPTIMIZATION,
        sample_actions: bool = True,
    ) -> None:
        super().__init__()
        save_plain_hyperparameters(self)
        if conditioning not in ("return", "text", "none"):
            raise ValueError(
                f"model.conditioning must be 'return', 'text' or 'none', got '{conditioning}'"
            )
        if not isinstance(num_actions, int) or num_actions < 1:
            raise ValueError(f"model.num_actions: ARP-DT predicts one of num_actions discrete "
                             f"actions, got {num_actions!r} (None: the data's are continuous)")
        shape = as_group(TransformerShape, transformer)
        self.return_loss = as_group(ReturnLoss, return_loss)
        self.optim = as_group(Optimization, optim)
        width = shape.width
        self.obs_encoder = POLICIES.build(obs_encoder, frame_stack=frame_stack)
        obs_dim = self.obs_encoder.out_dim * (2 if goal_conditioned else 1)
        self.embed_obs = nn.Linear(obs_dim, width)
        self.embed_action = nn.Embedding(num_actions, width)
        self.embed_timestep = (nn.Embedding(shape.max_timestep + 1, width)
                               if shape.timestep_embedding else None)
        if conditioning == "return":
            self.embed_condition = nn.Linear(1, width, bias=self.return_loss.embedding_bias)
        elif conditioning == "text":
            if text_encoder is None or not instruction:
                raise ValueError(
                    "model.conditioning 'text' needs model.text_encoder (an encoder spec) and "
                    "model.instruction"
                )
            self.register_buffer("instruction_embedding", _embed_text(text_encoder, instruction))
            self.embed_condition = nn.Linear(self.instruction_embedding.shape[-1], width)
        self.dropout = nn.Dropout(shape.dropout)
        self.blocks = nn.ModuleList(Block(width, shape.heads, shape.dropout)
                                    for _ in range(shape.layers))
        self.ln_f = nn.LayerNorm(width)
        self.action_head = nn.Linear(width, num_actions)
        predicts_returns = conditioning == "return" and self.return_loss.weight > 0
        self.return_head = nn.Linear(width, 1) if predicts_returns else None
        self.tokens_per_step = 2 if conditioning == "none" else 3
        self.val_loss = MeanMetric()
        self.val_accuracy = MulticlassAccuracy(num_classes=num_actions, average="micro")

    # --- the network -------------------------------------------------------------------
    @property
    def input_key(self) -> str:
        """Which per-frame inputs the observation encoder takes: ``frames`` or ``features``."""
        return self.obs_encoder.input_key

    def observation_inputs(self, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """[B, K, S, ...] per-frame inputs: cached features if the batch has them, else
        frames mapped through the encoder's ``frame_inputs`` (e.g. a frozen encoder)."""
        if self.input_key in batch:
            return batch[self.input_key]
        frames = batch["frames"]
        flat = self.obs_encoder.frame_inputs(frames.flatten(0, 2))
        return flat.reshape(*frames.shape[:3], *flat.shape[1:])

    def goal_inputs(self, goal: torch.Tensor) -> torch.Tensor:
        """A goal frame [B, H, W, 3] (or its cached features) as the encoder's per-frame input."""
        return self.obs_encoder.frame_inputs(goal) if goal.dtype == torch.uint8 else goal

    def embed_observations(
        self, observations: torch.Tensor, goal_embedding: torch.Tensor | None = None
    ) -> torch.Tensor:
        """[B, K, S, ...] stacked per-frame inputs -> [B, K, E]: the observation encoder's
        output, with the goal's (:meth:`embed_goal`, [B, E']) alongside when goal-conditioned."""
        b, k = observations.shape[:2]
        obs = self.obs_encoder(observations.flatten(0, 1)).reshape(b, k, -1)
        if not self.hparams.goal_conditioned:
            return obs
        if goal_embedding is None:
            raise ValueError("model.goal_conditioned is set but the batch has no 'goal'")
        return torch.cat([obs, goal_embedding[:, None].expand(b, k, -1)], -1)

    def embed_goal(self, goal: torch.Tensor) -> torch.Tensor:
        """The goal frame's per-frame input [B, ...] held still for S frames, encoded."""
        s = self.hparams.frame_stack
        return self.obs_encoder(goal[:, None].expand(len(goal), s, *goal.shape[1:]))

    def forward(
        self,
        observations: torch.Tensor,
        returns: torch.Tensor,
        actions: torch.Tensor,
        timesteps: torch.Tensor,
        mask: torch.Tensor,
        goal: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor | None]:
        """Action logits [B, K, A], return predictions R_hat_t / return_loss.scale [B, K] (or
        None) and the hidden state h(o_<=t, c_<=t, a_<t) [B, K, W] the action head reads."""
        goal_embedding = self.embed_goal(goal) if goal is not None else None
        return self.transformer(
            self.embed_observations(observations, goal_embedding), returns, actions, timesteps,
            mask,
        )

    def transformer(
        self,
        obs_embeddings: torch.Tensor,
        returns: torch.Tensor,
        actions: torch.Tensor,
        timesteps: torch.Tensor,
        mask: torch.Tensor,
    ) -> dict[str, torch.Tensor | None]:
        """The causal transformer and heads over already-encoded observations [B, K, E]."""
        b, k = mask.shape
        tokens = [self.embed_obs(obs_embeddings)]
        if self.hparams.conditioning == "return":
            scaled = returns.float() / self.return_loss.scale
            tokens.append(self.embed_condition(scaled[..., None]))
        elif self.hparams.conditioning == "text":
            tokens.append(self.embed_condition(self.instruction_embedding).expand(b, k, -1))
        tokens.append(self.embed_action(actions.clamp(min=0)))
        n = self.tokens_per_step
        x = torch.stack(tokens, dim=2)
        if self.embed_timestep is not None:
            last = self.embed_timestep.num_embeddings - 1  # later steps share the last row
            x = x + self.embed_timestep(timesteps.clamp(0, last))[:, :, None]
        x = x.reshape(b, k * n, -1)
        valid = mask[:, :, None].expand(b, k, n).reshape(b, k * n)
        allowed = causal_attention_mask(valid)
        x = self.dropout(x)
        for block in self.blocks:
            x = block(x, allowed)
        h = self.ln_f(x).reshape(b, k, n, -1)
        hidden = h[:, :, n - 2]
        return {
            "action_logits": self.action_head(hidden),
            "return_pred": (self.return_head(h[:, :, 0]).squeeze(-1)
                            if self.return_head is not None else None),
            "hidden": hidden,
        }

    def forward_batch(self, batch: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor | None]:
        goal = self.goal_inputs(batch["goal"]) if "goal" in batch else None
        return self(
            self.observation_inputs(batch), batch["returns"], batch["actions"],
            batch["timesteps"], batch["mask"], goal,
        )

    def loss(self, batch: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, dict, dict]:
        out = self.forward_batch(batch)
        loss, parts = arp_dt_loss(
            out["action_logits"], batch["target_actions"], out["return_pred"],
            batch["returns"].float() / self.return_loss.scale, batch["mask"],
            self.return_loss.weight,
        )
        return loss, parts, out

    # --- Lightning hooks ---------------------------------------------------------------
    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None) if self._trainer else None
        if dm is not None and self.hparams.conditioning == "return" and dm.hparams.label is None:
            raise ValueError("model.conditioning 'return' needs data.label (a return label)")

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        loss, parts, _ = self.loss(batch)
        size = int(batch["mask"].shape[0])
        self.log("train/loss", loss, prog_bar=True, batch_size=size)
        self.log_dict({f"train/{k}": v for k, v in parts.items()}, batch_size=size)
        return loss

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        loss, _, out = self.loss(batch)
        valid = batch["mask"]
        self.val_loss.update(loss, weight=int(valid.sum()))
        self.val_accuracy.update(out["action_logits"][valid], batch["target_actions"][valid])
        self.log("val/loss", self.val_loss, prog_bar=True)
        self.log("val/action_accuracy", self.val_accuracy)

    def configure_optimizers(self) -> dict[str, Any]:
        return adamw_warmup_cosine(self, self.optim, fused=True)

    # --- acting ------------------------------------------------------------------------
    @torch.no_grad()
    def act(
        self,
        obs_embeddings: torch.Tensor,
        returns: torch.Tensor,
        actions: torch.Tensor,
        timesteps: torch.Tensor,
        mask: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Actions [B] (on the CPU) and hidden states [B, W] at the last step of a rollout
        context of K encoded observations [B, K, E] (see :meth:`embed_observations`);
        ``returns``, ``actions``, ``timesteps`` and ``mask`` are [B, K], the last action unused.
        """
        out = self.transformer(obs_embeddings, returns, actions, timesteps, mask)
        logits = out["action_logits"][:, -1].float().cpu()
        if self.hparams.sample_actions:
            action = torch.multinomial(logits.softmax(-1), 1, generator=generator)[:, 0]
        else:
            action = logits.argmax(-1)
        return action, out["hidden"][:, -1]


def _embed_text(spec: Mapping[str, Any], instruction: str) -> torch.Tensor:
    from arp_lightning.encoder import build_encoder

    with torch.no_grad():
        return build_encoder(spec).encode_text([instruction])[0].float()
