"""open_clip encoders: any open_clip architecture, with a pretrained tag or a local checkpoint.

The paper's encoder is ``ViT-B-16`` with the ``openai`` weights (configs/encoders/
vit_b16_openai.yaml). Weights are never fetched by this project: a tag whose weights are not
in open_clip's cache fails in one line that names the alternatives. Each encoder built logs
one INFO line naming its weights and its fingerprint.
"""

from __future__ import annotations

import contextlib
import difflib
import logging
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any
from unittest import mock

import open_clip
import torch
from safetensors import safe_open

from arp_lightning.encoder import Encoder, EncoderError, MultiscaleFeatures
from arp_lightning.grounding import (
    LOCATOR_PREFIX,
    agent_centred_embedding,
    agent_centred_pool,
    patch_embeddings,
)
from arp_lightning.registry import ENCODERS

CHECKPOINT_SUFFIXES = (".pt", ".pth", ".bin", ".safetensors", ".ckpt")
LOG = logging.getLogger(__name__)
RANDOM_INIT_CLAIM = "initialized randomly"  # what open_clip logs for pretrained=None


def _looks_like_path(pretrained: str) -> bool:
    return os.sep in pretrained or pretrained.endswith(CHECKPOINT_SUFFIXES)


@contextlib.contextmanager
def _hub_offline() -> Iterator[None]:
    """Hugging Face Hub offline mode (what ``HF_HUB_OFFLINE=1`` sets): cached files only."""
    import huggingface_hub.constants as hub

    with mock.patch.object(hub, "HF_HUB_OFFLINE", True):
        yield


@contextlib.contextmanager
def _weights_loaded_after() -> Iterator[None]:
    """open_clip's log without its claim of random weights, while building an architecture
    whose weights are loaded right after."""
    factory_log = logging.getLogger("open_clip.factory")

    def not_a_random_init_claim(record: logging.LogRecord) -> bool:
        return RANDOM_INIT_CLAIM not in record.getMessage()

    factory_log.addFilter(not_a_random_init_claim)
    try:
        yield
    finally:
        factory_log.removeFilter(not_a_random_init_claim)


def create_open_clip_model(
    model: str, pretrained: str | None, *, cache_dir: str | None = None, seed: int = 0
) -> torch.nn.Module:
    """An open_clip model from a tag or a file; seeded random weights for ``pretrained=None``."""
    if model not in open_clip.list_models():
        close = difflib.get_close_matches(model, open_clip.list_models(), n=5)
        raise EncoderError(
            f"encoder.model: unknown open_clip model '{model}'"
            + (f"; close matches: {', '.join(close)}" if close else "; see open_clip.list_models()")
        )
    if pretrained is None:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            return open_clip.create_model(model, pretrained=None)
    if _looks_like_path(pretrained) or Path(pretrained).is_file():
        if not Path(pretrained).is_file():
            raise EncoderError(f"encoder.pretrained: checkpoint file {pretrained} not found")
        try:
            return open_clip.create_model(model, pretrained=pretrained)
        except (RuntimeError, KeyError, OSError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise EncoderError(
                f"encoder.pretrained: {pretrained} is not an open_clip '{model}' "
                f"checkpoint: {first}"
            ) from None
    tags = open_clip.list_pretrained_tags_by_model(model)
    if pretrained not in tags:
        raise EncoderError(
            f"encoder.pretrained: '{pretrained}' is neither a file nor a tag of '{model}' "
            f"(tags: {', '.join(tags) or 'none'})"
        )
    try:
        with _hub_offline():
            return open_clip.create_model(model, pretrained=pretrained, cache_dir=cache_dir)
    except RuntimeError:
        raise EncoderError(
            f"encoder.pretrained: the '{pretrained}' weights of {model} are not cached and cannot "
            "be downloaded here; give a local checkpoint path as `pretrained`, or use the "
            "project-pretrained `mini_clip` encoder (configs/encoders/mini_clip.yaml)"
        ) from None


def read_locator(pretrained: str | None) -> dict[str, torch.Tensor]:
    """The agent-locating head's weights in a safetensors checkpoint (none: {})."""
    if pretrained is None or not pretrained.endswith(".safetensors") or not Path(
            pretrained).is_file():
        return {}
    with safe_open(pretrained, framework="pt") as f:
        return {k[len(LOCATOR_PREFIX):]: f.get_tensor(k) for k in f.keys()
                if k.startswith(LOCATOR_PREFIX)}


def create_with_locator(model: str, pretrained: str, seed: int) -> torch.nn.Module:
    """The open_clip model of a checkpoint that also holds a locating head (which open_clip's
    strict loader would refuse)."""
    with _weights_loaded_after():
        net = create_open_clip_model(model, None, seed=seed)
    with safe_open(pretrained, framework="pt") as f:
        state = {k: f.get_tensor(k) for k in f.keys() if not k.startswith(LOCATOR_PREFIX)}
    try:
        net.load_state_dict(state)
    except RuntimeError as exc:
        raise EncoderError(f"encoder.pretrained: {pretrained} is not an open_clip '{model}' "
                           f"checkpoint: {str(exc).strip().splitlines()[0]}") from None
    return net


def check_agent_centred(settings: dict[str, float] | None, locator: torch.nn.Module | None,
                        pretrained: str | None) -> dict[str, float] | None:
    """``agent_centred`` as {width, weight}, or one line saying what is wrong with it."""
    if not settings:
        return None
    if locator is None:
        raise EncoderError(f"encoder.agent_centred: the weights {pretrained} have no "
                           "agent-locating head (mini-CLIP v4 and later have one)")
    if not isinstance(settings, dict) or set(settings) != {"width", "weight"}:
        raise EncoderError("encoder.agent_centred: expected {width: <patches>, weight: <0..1>}, "
                           f"got {settings!r}")
    width, weight = float(settings["width"]), float(settings["weight"])
    if width <= 0 or not 0.0 <= weight <= 1.0:
        raise EncoderError(f"encoder.agent_centred: width must be > 0 and weight in [0, 1], got "
                           f"width {width}, weight {weight}")
    return {"width": width, "weight": weight}


@ENCODERS.register("open_clip")
class OpenClipEncoder(Encoder):
    """Any open_clip model (``model``) with a ``pretrained`` tag, a checkpoint path, or None.

    ``pretrained: null`` gives random weights drawn with ``seed`` (for tests and speed runs).
    A checkpoint with an agent-locating head (the mini-CLIP's, from v4) gives grounded patch
    embeddings and the agent's place in :meth:`multiscale_pixels`, and with
    ``agent_centred: {width: s, weight: lambda}`` the image embedding is the agent-centred
    blend of :mod:`arp_lightning.grounding` rather than the global embedding alone.
    """

    def __init__(
        self,
        model: str = "ViT-B-16",
        pretrained: str | None = "openai",
        *,
        cache_dir: str | None = None,
        seed: int = 0,
        device: str = "cpu",
        precision: str = "float32",
        batch_size: int = 256,
        agent_centred: dict[str, float] | None = None,
    ) -> None:
        super().__init__(device=device, precision=precision, batch_size=batch_size)
        self.model_name = model
        self.pretrained = pretrained
        self.seed = seed
        locator = read_locator(pretrained)
        if locator:
            self.model = create_with_locator(model, pretrained, seed)
            self.agent_locator = torch.nn.Linear(locator["weight"].shape[1], 1)
            self.agent_locator.load_state_dict(locator)
        else:
            self.model = create_open_clip_model(model, pretrained, cache_dir=cache_dir, seed=seed)
            self.agent_locator = None
        self.agent_centred = check_agent_centred(agent_centred, self.agent_locator, pretrained)
        self.requires_grad_(False).eval()  # a frozen feature extractor, as in the paper
        self.to(device=torch.device(device), dtype=self.dtype)
        cfg = self.model.visual.preprocess_cfg
        size = cfg["size"]
        self.image_size = (size, size) if isinstance(size, int) else tuple(size)
        self.mean, self.std = tuple(cfg["mean"]), tuple(cfg["std"])
        self.embed_dim = int(open_clip.get_model_config(model)["embed_dim"])
        self._tokenizer = open_clip.get_tokenizer(model)
        if LOG.isEnabledFor(logging.INFO):  # the fingerprint digests every weight
            LOG.info("encoder open_clip %s: %s (fingerprint %s)", model, self.weights_text(),
                     self.compute_fingerprint())

    def weights_text(self) -> str:
        """Which weights the model holds, in words (the log line of :meth:`__init__`)."""
        if self.pretrained is None:
            return f"random weights (seed {self.seed})"
        if Path(self.pretrained).is_file():
            return f"weights loaded from {self.pretrained}"
        return f"the '{self.pretrained}' weights of open_clip"

    def describe(self) -> dict[str, Any]:
        weights = self.pretrained
        if weights is not None and Path(weights).is_file():
            weights = f"file:{Path(weights).name}"
        elif weights is None:
            weights = f"random:seed={self.seed}"
        described = {"encoder": "open_clip", "model": self.model_name, "weights": weights,
                     "config": open_clip.get_model_config(self.model_name)}
        if self.agent_centred:
            described["agent_centred"] = self.agent_centred
        return described

    def forward_pixels(self, pixels: torch.Tensor) -> torch.Tensor:
        if self.agent_centred:
            return self.multiscale_pixels(pixels).final
        return self.model.encode_image(pixels, normalize=False)

    def tokenize(self, texts: Sequence[str]) -> torch.Tensor:
        return self._tokenizer(list(texts))

    def forward_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.model.encode_text(tokens, normalize=False)

    def multiscale_pixels(self, pixels: torch.Tensor) -> MultiscaleFeatures:
        out = self.model.forward_intermediates(
            image=pixels, normalize=False, image_output_extra_tokens=True
        )
        blocks = torch.cat(out["image_intermediates_prefix"], dim=1)  # class token of each block
        patches = out["image_intermediates"][-1].permute(0, 2, 3, 1)  # NCHW -> [B, h, w, C]
        final = out["image_features"].float()
        if self.agent_locator is None:
            return MultiscaleFeatures(blocks.float(), final, patches.float())
        patch_emb = patch_embeddings(self.model.visual, patches).float()
        agent_logits = self.agent_locator(patches).squeeze(-1).float()
        if self.agent_centred:
            centred = agent_centred_pool(patch_emb, agent_logits, self.agent_centred["width"])
            final = agent_centred_embedding(final, centred, self.agent_centred["weight"])
        return MultiscaleFeatures(blocks.float(), final, patches.float(), patch_emb, agent_logits)

    def multiscale_tokens(self, tokens: torch.Tensor) -> MultiscaleFeatures:
        out = self.model.forward_intermediates(text=tokens, normalize=False)
        eot = tokens.argmax(dim=-1)  # CLIP's end-of-text token has the largest id
        rows = torch.arange(len(tokens), device=tokens.device)
        blocks = torch.stack([x[rows, eot] for x in out["text_intermediates"]], dim=1)
        return MultiscaleFeatures(blocks.float(), out["text_features"].float())
