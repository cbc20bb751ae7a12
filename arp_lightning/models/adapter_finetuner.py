"""Fine-tuning CLIP with adapters, VIP and inverse dynamics (ARP-DT+; section 3.3, appendix D).

The CLIP encoder stays frozen. A CLIP-Adapter (Gao et al., 2021) on each tower maps the
multi-scale features (per-block class / end-of-text tokens concatenated with the final
embedding) through a 2-layer MLP and blends the result with the frozen embedding:
``f = ratio * MLP(multi-scale) + (1 - ratio) * f_frozen``. The adapted towers give the
value ``v(o, x) = scale * cos(f_vis(o), f_txt(x))``, trained with
``L_FT = L_VIP + beta * L_IDM`` (:func:`arp_lightning.losses.vip_loss`,
:func:`arp_lightning.losses.idm_loss`). Only the adapters and the IDM head learn.

With ``centred_widths`` the image adapter also reads the agent-centred pools of the base's
grounded patch embeddings (:mod:`arp_lightning.grounding`) at those widths: what is near the
agent, whatever its place in the frame, so that VIP on demonstrations whose goal never moves
learns the object rather than the training goal's place (which a conv pool of the whole
patch grid lets it learn).

The fine-tuned checkpoint is itself an encoder: the ``adapter`` plugin loads it as an
:class:`AdaptedEncoder`, which ``arp label`` and online evaluation use like any other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
import torch.nn.functional as F
import torchmetrics

from arp_lightning.encoder import (
    Encoder,
    EncoderError,
    MultiscaleFeatures,
    build_encoder,
    patch_key,
)
from arp_lightning.losses import idm_loss, vip_loss
from arp_lightning.models.hyperparameters import as_group, save_plain_hyperparameters

BASE_PREFIX = "encoder.base."


@dataclass(frozen=True)
class Adapter:
    """The CLIP-Adapter on each tower (appendix D: 2 layers of 1024 units).

    Args:
        hidden: the adapter MLP's width (paper: 1024).
        ratio: the residual ratio, ``f = ratio * MLP(features) + (1 - ratio) * f_frozen``.
        centred_widths: widths in patches of the agent-centred pools the image adapter also
            reads (e.g. [1, 2, 4]; empty: the paper's multi-scale features only).
    """

    hidden: int = 1024
    ratio: float = 0.2
    centred_widths: tuple[float, ...] = ()


class ClipAdapter(torch.nn.Module):
    """CLIP-Adapter over multi-scale features: ``ratio * MLP(features) + (1 - ratio) * final``.

    ``features`` [B, in_dim] ends with the frozen final embedding [B, out_dim]
    (:meth:`arp_lightning.encoder.MultiscaleFeatures.flat`).
    """

    def __init__(self, in_dim: int, out_dim: int, hidden: int = 1024, ratio: float = 0.2):
        super().__init__()
        if not 0.0 <= ratio <= 1.0:
            raise EncoderError(f"adapter ratio must be in [0, 1], got {ratio}")
        self.out_dim, self.ratio = out_dim, ratio
        self.mlp = torch.nn.Sequential(
            torch.nn.Linear(in_dim, hidden),
            torch.nn.ReLU(),
            torch.nn.Linear(hidden, out_dim),
            torch.nn.ReLU(),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        final = features[:, -self.out_dim :]
        return self.ratio * self.mlp(features) + (1.0 - self.ratio) * final


class AdaptedEncoder(Encoder):
    """A frozen base encoder with a CLIP-Adapter on each tower; an :class:`Encoder` itself.

    Preprocessing is the base encoder's, so labelling, fine-tuning and online rewards see
    frames exactly alike.
    """

    def __init__(
        self,
        base: dict[str, Any],
        hidden: int = 1024,
        ratio: float = 0.2,
        centred_widths: Sequence[float] = (),
        *,
        device: str = "cpu",
        batch_size: int = 256,
    ) -> None:
        base_encoder = build_encoder(dict(base), device=device, batch_size=batch_size)
        if centred_widths and getattr(base_encoder, "agent_locator", None) is None:
            raise EncoderError("model.adapter.centred_widths: the base encoder has no "
                               "agent-locating head (mini-CLIP v4 and later have one)")
        if any(float(s) <= 0 for s in centred_widths):
            raise EncoderError(f"model.adapter.centred_widths: widths must be > 0, got "
                               f"{centred_widths}")
        self.centred_widths = tuple(float(s) for s in centred_widths)
        super().__init__(device=device, precision=base_encoder.precision, batch_size=batch_size)
        self.base = base_encoder.requires_grad_(False).eval()
        self.embed_dim = base_encoder.embed_dim
        self.image_size = base_encoder.image_size
        self.mean, self.std = base_encoder.mean, base_encoder.std
        with torch.no_grad():
            probe = torch.zeros(1, *self.image_size, 3, dtype=torch.uint8)
            image_dim = self.adapter_input(base_encoder.multiscale_image_features(probe)).shape[1]
            text_dim = base_encoder.multiscale_text_features(["a"]).flat().shape[1]
        self.image_adapter = ClipAdapter(image_dim, self.embed_dim, hidden, ratio)
        self.text_adapter = ClipAdapter(text_dim, self.embed_dim, hidden, ratio)
        self.to(device)

    def train(self, mode: bool = True) -> AdaptedEncoder:
        super().train(mode)
        self.base.eval()  # frozen: no dropout or norm-statistic updates
        return self

    def adapter_input(self, features: MultiscaleFeatures) -> torch.Tensor:
        """What the image adapter reads: the multi-scale features, with the agent-centred
        pools at ``centred_widths`` before the final embedding."""
        return features.flat(self.centred_widths)

    @torch.no_grad()
    def image_adapter_input(self, frames: torch.Tensor) -> torch.Tensor:
        """:meth:`adapter_input` of uint8 frames [B, H, W, 3] (what fine-tuning caches)."""
        return self.adapter_input(self.base.multiscale_image_features(frames))

    def forward_pixels(self, pixels: torch.Tensor) -> torch.Tensor:
        return self.image_adapter(self.adapter_input(self.base.multiscale_pixels(pixels)))

    def forward_pixels_with_bases(
        self, pixels: torch.Tensor, patches: bool = False
    ) -> dict[str, torch.Tensor]:
        """The adapted embedding and the base's, whose final embedding the adapter reads
        anyway; ``patches``: the base's patch tokens too (the adapters do not change them)."""
        features = self.base.multiscale_pixels(pixels)
        out = {self.fingerprint: self.image_adapter(self.adapter_input(features)),
               self.base.fingerprint: features.final}
        if patches:
            out[patch_key(self.base.fingerprint)] = self.base.patches_of(features)
        return out

    @property
    def patch_encoder(self) -> Encoder:
        return self.base

    def tokenize(self, texts):
        return self.base.tokenize(texts)

    def forward_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.text_adapter(self.base.multiscale_tokens(tokens).flat())

    def multiscale_pixels(self, pixels: torch.Tensor):
        return self.base.multiscale_pixels(pixels)

    def multiscale_tokens(self, tokens: torch.Tensor):
        return self.base.multiscale_tokens(tokens)

    def describe(self) -> dict[str, Any]:
        adapter = {"hidden": self.image_adapter.mlp[0].out_features,
                   "ratio": self.image_adapter.ratio}
        if self.centred_widths:
            adapter["centred_widths"] = list(self.centred_widths)
        return {"encoder": "adapter", "adapter": adapter, "base": self.base.describe()}

    @classmethod
    def from_checkpoint(
        cls, checkpoint: str | Path, *, device: str = "cpu", batch_size: int = 256
    ) -> AdaptedEncoder:
        """The adapted encoder of an :class:`AdapterFinetuner` checkpoint (weights only)."""
        path = Path(checkpoint)
        if not path.is_file():
            raise EncoderError(f"encoder.checkpoint: adapter checkpoint {path} not found")
        try:
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
            hp = ckpt["hyper_parameters"]
            state = ckpt["state_dict"]
        except (RuntimeError, KeyError, OSError) as exc:
            raise EncoderError(f"encoder.checkpoint: {path} is not an adapter checkpoint: "
                               f"{str(exc).splitlines()[0] if str(exc) else exc!r}") from None
        adapter = as_group(Adapter, hp["adapter"])
        encoder = cls(hp["encoder"], adapter.hidden, adapter.ratio, adapter.centred_widths,
                      device=device, batch_size=batch_size)
        if encoder.base.fingerprint != ckpt.get("base_fingerprint"):
            raise EncoderError(
                f"encoder.checkpoint: {path} was fine-tuned on a different base encoder "
                f"(fingerprint {ckpt.get('base_fingerprint')}, now {encoder.base.fingerprint})"
            )
        prefix = "encoder."
        adapters = {k[len(prefix):]: v for k, v in state.items()
                    if k.startswith(prefix) and not k.startswith(BASE_PREFIX)}
        missing, unexpected = encoder.load_state_dict(adapters, strict=False)
        missing = [k for k in missing if not k.startswith("base.")]
        if missing or unexpected:
            raise EncoderError(f"encoder.checkpoint: {path} does not match the adapter "
                               f"(missing {missing[:3]}, unexpected {unexpected[:3]})")
        return encoder.eval()


class AdapterFinetuner(pl.LightningModule):
    """Trains the CLIP-Adapters and an IDM head with L_FT = vip_weight * L_VIP + beta * L_IDM.

    Batches (from :class:`arp_lightning.data.finetune_data.FinetuneDataModule`) hold
    ``first`` (o_1 of the episode), ``obs`` (o_t), ``next`` (o_{t+1}), ``action`` (a_t) and
    ``reward`` (the VIP reward of the transition: 0 into a successful episode's final
    frame, -1 otherwise), with observations as uint8 frames [B, H, W, 3] or as cached
    multi-scale features [B, F].

    Args:
        encoder: spec of the frozen base encoder (``{name: mini_clip, ...}``).
        instruction: the task's instruction x.
        action_dim: the IDM head's outputs: the size of a discrete action space (logits,
            cross entropy), or of a continuous action vector (Box; its prediction, MSE);
            under ``arp fit``, the training store's (linked from the data).
        adapter: the CLIP-Adapters (:class:`Adapter`).
        idm_hidden: width of the 2-layer IDM MLP.
        value_scale: v = value_scale * cos; CLIP's logit scale (100) as the reward uses.
        gamma: VIP discount (0.98).
        beta: IDM weight (1.5 CoinRun, 2.0 Maze); 0 is the VIP-only ablation.
        vip_weight: VIP weight; 0 is the IDM-only ablation.
        lr, weight_decay: AdamW (1e-4, 1e-3).
    """

    strict_loading = False  # checkpoints leave out the frozen base encoder

    def __init__(
        self,
        encoder: dict[str, Any],
        instruction: str,
        action_dim: int = 15,
        adapter: Adapter = Adapter(),
        idm_hidden: int = 512,
        value_scale: float = 100.0,
        gamma: float = 0.98,
        beta: float = 2.0,
        vip_weight: float = 1.0,
        lr: float = 1e-4,
        weight_decay: float = 1e-3,
    ) -> None:
        super().__init__()
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"model.gamma: expected 0 <= gamma < 1, got {gamma}")
        if beta < 0 or vip_weight < 0 or beta + vip_weight == 0:
            raise ValueError("model.beta and model.vip_weight: non-negative, not both 0")
        save_plain_hyperparameters(self)
        adapter = as_group(Adapter, adapter)
        self.encoder = AdaptedEncoder(encoder, adapter.hidden, adapter.ratio,
                                      adapter.centred_widths)
        d = self.encoder.embed_dim
        self.idm_head = torch.nn.Sequential(
            torch.nn.Linear(3 * d, idm_hidden), torch.nn.ReLU(), torch.nn.Linear(idm_hidden,
                                                                                 action_dim)
        )
        with torch.no_grad():
            text = self.encoder.base.multiscale_text_features([instruction]).flat()
        self.register_buffer("text_features", text, persistent=False)
        self.val_idm_accuracy = torchmetrics.classification.MulticlassAccuracy(
            num_classes=action_dim, average="micro"
        )

    def image_features(self, x: torch.Tensor) -> torch.Tensor:
        """Adapted image features of uint8 frames or of cached multi-scale features."""
        if x.dtype == torch.uint8:
            x = self.encoder.image_adapter_input(x)
        return self.encoder.image_adapter(x.float())

    def value(self, image: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        """v(o, x) = value_scale * cos(f_vis(o), f_txt(x))."""
        return self.hparams.value_scale * F.cosine_similarity(image, text.expand_as(image), dim=-1)

    def losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        text = self.encoder.text_adapter(self.text_features)
        first, obs, nxt = (self.image_features(batch[k]) for k in ("first", "obs", "next"))
        vip = vip_loss(self.value(first, text), self.value(obs, text), self.value(nxt, text),
                       batch["reward"], self.hparams.gamma)
        logits = self.idm_head(torch.cat([obs, nxt, text.expand_as(obs)], dim=-1))
        idm = idm_loss(logits, batch["action"])
        loss = self.hparams.vip_weight * vip + self.hparams.beta * idm
        return {"loss": loss, "vip": vip, "idm": idm, "logits": logits}

    def training_step(self, batch, batch_idx):
        out = self.losses(batch)
        n = len(batch["action"])
        self.log_dict({f"train/{k}": out[k] for k in ("loss", "vip", "idm")}, batch_size=n,
                      prog_bar=False, sync_dist=True)
        return out["loss"]

    def validation_step(self, batch, batch_idx):
        out = self.losses(batch)
        n = len(batch["action"])
        self.log_dict({f"val/{k}": out[k] for k in ("loss", "vip", "idm")}, batch_size=n,
                      prog_bar=True, sync_dist=True)
        if not batch["action"].dtype.is_floating_point:  # continuous actions: the MSE is idm
            self.val_idm_accuracy(out["logits"], batch["action"])
            self.log("val/idm_accuracy", self.val_idm_accuracy, batch_size=n)

    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None)
        if getattr(dm, "cache_features", False):
            dm.use_feature_cache(self.encoder)  # of the frozen base: the same features always

    def configure_optimizers(self):
        params = [p for p in self.parameters() if p.requires_grad]
        return torch.optim.AdamW(params, lr=self.hparams.lr,
                                 weight_decay=self.hparams.weight_decay, fused=True)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        state = checkpoint["state_dict"]
        for key in [k for k in state if k.startswith(BASE_PREFIX)]:
            del state[key]
        checkpoint["base_fingerprint"] = self.encoder.base.fingerprint
