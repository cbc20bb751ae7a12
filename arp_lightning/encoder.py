"""Encoders: the vision-language models of r_t = s(f_vis(o_t), f_txt(x)) (paper, section 3.1).

An :class:`Encoder` is a vision-language model that owns its preprocessing, so labelling
(``arp label``), encoder fine-tuning and online evaluation see frames exactly alike:
``uint8 [B, H, W, 3]`` frames are resized (shortest side, bicubic, then centre crop) to the
model's input size, scaled to [0, 1] and normalized with the model's mean and std, in
batches of ``batch_size``, on the encoder's device, in its dtype (float32 unless configured);
embeddings come back as float32. The rewards that score its embeddings, and the reward
model that ties the two together, are in :mod:`arp_lightning.reward`.

Building encoders from configs (plugins in ``plugins/encoders``)::

    build_encoder({"name": "mini_clip", "checkpoint": None})   # random weights, seed 0
    build_encoder({"name": "mini_clip"})                       # the project-pretrained one
    build_encoder({"name": "open_clip", "model": "ViT-B-16", "pretrained": "openai"})
    build_encoder({"name": "open_clip", "model": "ViT-B-16", "pretrained": None})  # random
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from arp_lightning.fingerprint import canonical_json, fingerprint
from arp_lightning.grounding import agent_centred_pool

Frames = torch.Tensor | np.ndarray

DTYPES = {"float32": torch.float32, "float16": torch.float16, "bfloat16": torch.bfloat16}


class EncoderError(ValueError):
    """Frames, texts, weights or settings an encoder cannot take; the message says why."""


@dataclass(frozen=True)
class MultiscaleFeatures:
    """Features from every block of a tower plus its final embedding (section 3.3).

    ``blocks`` [B, num_blocks, width]: the class token after each vision block, or the
    end-of-text token after each text block; ``final`` [B, D]: the (unnormalized) embedding;
    ``patches`` [B, h, w, width]: the last vision block's patch tokens, which keep where
    things are in the frame (None for text, or for an encoder without a patch grid);
    ``patch_emb`` [B, h, w, D]: those tokens in the joint space and ``agent_logits`` [B, h, w]:
    the agent-locating head's logits, for an encoder that has the head
    (:mod:`arp_lightning.grounding`).
    """

    blocks: torch.Tensor
    final: torch.Tensor
    patches: torch.Tensor | None = None
    patch_emb: torch.Tensor | None = None
    agent_logits: torch.Tensor | None = None

    def flat(self, centred_widths: Sequence[float] = ()) -> torch.Tensor:
        """[B, num_blocks * width (+ len(centred_widths) * D) + D]: intermediate tokens, the
        agent-centred pools of the patch embeddings at each width in patches (if asked), and
        the embedding, concatenated."""
        pools = [agent_centred_pool(self.patch_emb, self.agent_logits, s) for s in centred_widths]
        return torch.cat([self.blocks.flatten(1), *pools, self.final], dim=1)


def patch_key(fingerprint: str) -> str:
    """The key of an encoder's patch tokens among :meth:`Encoder.forward_pixels_with_bases`'s
    outputs, beside its embedding's key (the fingerprint itself)."""
    return f"{fingerprint}/patches"


def joined_fingerprint(*parts: Any) -> str:
    """The :func:`~arp_lightning.fingerprint.fingerprint` of the parts' canonical JSON texts
    one after another: the identity of an encoder (its description, preprocessing and
    weights' digest) or of a reward model (the fingerprints of its pieces), as labels and
    the results ledgers record it."""
    return fingerprint("".join(map(canonical_json, parts)).encode())


def state_dict_digest(module: torch.nn.Module) -> str:
    """A digest of a module's weights (names, shapes, dtypes and values)."""
    h = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        h.update(f"{name}:{tuple(t.shape)}:{t.dtype}".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()[:16]


class Encoder(torch.nn.Module):
    """Base of all encoders: preprocessing, batching, validation and the fingerprint.

    Subclasses set ``embed_dim``, ``image_size`` (H, W), ``mean``, ``std`` and implement
    :meth:`forward_pixels`, :meth:`tokenize`, :meth:`forward_tokens`,
    :meth:`multiscale_pixels`, :meth:`multiscale_tokens` and :meth:`describe`. Built-in
    encoders come frozen (eval mode, no parameter requires grad), as the paper's CLIP is;
    a trainer that updates one turns gradients back on.
    """

    embed_dim: int
    image_size: tuple[int, int]
    mean: tuple[float, float, float]
    std: tuple[float, float, float]

    def __init__(
        self, *, device: str = "cpu", precision: str = "float32", batch_size: int = 256
    ) -> None:
        super().__init__()
        if precision not in DTYPES:
            raise EncoderError(f"precision must be one of {sorted(DTYPES)}, got '{precision}'")
        if batch_size < 1:
            raise EncoderError(f"batch_size must be >= 1, got {batch_size}")
        self.device_name = str(device)
        self.dtype = DTYPES[precision]
        self.precision = precision
        self.batch_size = int(batch_size)
        self._fingerprint: str | None = None

    # --- what subclasses provide -----------------------------------------------------
    def forward_pixels(self, pixels: torch.Tensor) -> torch.Tensor:
        """Image embeddings [B, D] of preprocessed pixels [B, 3, h, w] (no batching)."""
        raise NotImplementedError

    def tokenize(self, texts: Sequence[str]) -> torch.Tensor:
        raise NotImplementedError

    def forward_tokens(self, tokens: torch.Tensor) -> torch.Tensor:
        """Text embeddings [B, D] of tokenized texts."""
        raise NotImplementedError

    def multiscale_pixels(self, pixels: torch.Tensor) -> MultiscaleFeatures:
        raise NotImplementedError

    def multiscale_tokens(self, tokens: torch.Tensor) -> MultiscaleFeatures:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """What identifies the model and its weights besides their values (name, tag, path)."""
        raise NotImplementedError

    def forward_pixels_with_bases(
        self, pixels: torch.Tensor, patches: bool = False
    ) -> dict[str, torch.Tensor]:
        """Image embeddings [B, D] of preprocessed pixels keyed by fingerprint: this encoder's
        and those of the encoders it is built on, from one pass of the tower they share.
        An encoder built on none gives its own only. ``patches`` adds the patch tokens
        [B, h, w, C] of the tower that made them, under :func:`patch_key` of its fingerprint."""
        if not patches:
            return {self.fingerprint: self.forward_pixels(pixels)}
        features = self.multiscale_pixels(pixels)
        return {self.fingerprint: features.final,
                patch_key(self.patch_encoder.fingerprint): self.patches_of(features)}

    @property
    def patch_encoder(self) -> Encoder:
        """The encoder whose patch tokens this one gives (itself; an adapter's base)."""
        return self

    def patches_of(self, features: MultiscaleFeatures) -> torch.Tensor:
        if features.patches is None:
            raise EncoderError(f"{type(self).__name__} gives no patch tokens (it has no patch "
                               "grid); use a policy on its image embeddings instead")
        return features.patches

    # --- preprocessing -----------------------------------------------------------------
    def check_frames(self, frames: Frames) -> torch.Tensor:
        """``frames`` as a uint8 [B, H, W, 3] tensor, or one clear error about its layout."""
        if isinstance(frames, np.ndarray):
            frames = torch.from_numpy(np.ascontiguousarray(frames))
        if not isinstance(frames, torch.Tensor):
            kind = type(frames).__name__
            raise EncoderError(f"frames must be a uint8 tensor or array, got {kind}")
        if frames.dtype != torch.uint8:
            raise EncoderError(f"frames must be uint8 RGB in [0, 255], got dtype {frames.dtype}")
        if frames.ndim != 4 or frames.shape[-1] != 3:
            hint = (
                " (channels-first? the encoder takes channels-last [B, H, W, 3])"
                if frames.ndim == 4 and frames.shape[1] == 3
                else " (a single frame? add a batch dimension)" if frames.ndim == 3 else ""
            )
            raise EncoderError(
                f"frames must have shape [B, H, W, 3], got {list(frames.shape)}{hint}"
            )
        h, w = frames.shape[1:3]
        if min(h, w) < 2 or max(h, w) > 8 * min(h, w):
            raise EncoderError(
                f"frames of size {h}x{w} cannot be resized to the encoder's input "
                f"{self.image_size[0]}x{self.image_size[1]} (need both sides >= 2 and an "
                "aspect ratio of at most 8)"
            )
        return frames

    def preprocess(self, frames: Frames) -> torch.Tensor:
        """uint8 [B, H, W, 3] -> normalized [B, 3, h, w] on the encoder's device and dtype.

        Resize the shortest side to the input size (bicubic, antialiased, clamped to [0, 1]
        like PIL's uint8 output), centre-crop, normalize: open_clip's eval transform, batched.
        """
        frames = self.check_frames(frames).to(self.device)
        x = frames.permute(0, 3, 1, 2).float().div_(255.0)
        th, tw = self.image_size
        h, w = x.shape[-2:]
        if (h, w) != (th, tw):
            scale = max(th / h, tw / w)
            size = (max(th, round(h * scale)), max(tw, round(w * scale)))
            x = F.interpolate(x, size=size, mode="bicubic", antialias=True, align_corners=False)
            x = x.clamp_(0.0, 1.0)
            top, left = (size[0] - th) // 2, (size[1] - tw) // 2
            x = x[:, :, top : top + th, left : left + tw]
        mean = torch.tensor(self.mean, device=x.device).view(1, 3, 1, 1)
        std = torch.tensor(self.std, device=x.device).view(1, 3, 1, 1)
        return ((x - mean) / std).to(self.dtype)

    # --- the public API ----------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        first = next(self.parameters(), None)
        return first.device if first is not None else torch.device(self.device_name)

    def _per_batch(self, frames: Frames, forward: Callable[[torch.Tensor], Any]) -> list[Any]:
        """``forward`` on the preprocessed pixels of each ``batch_size`` slice of the frames."""
        frames = self.check_frames(frames)
        return [forward(self.preprocess(frames[a : a + self.batch_size]))
                for a in range(0, len(frames), self.batch_size)]

    def encode_images(self, frames: Frames) -> torch.Tensor:
        """Image embeddings float32 [B, D] of uint8 frames [B, H, W, 3], batched."""
        out = [x.float() for x in self._per_batch(frames, self.forward_pixels)]
        return torch.cat(out) if out else torch.zeros(0, self.embed_dim, device=self.device)

    def encode_images_with_bases(
        self, frames: Frames, patches: bool = False
    ) -> dict[str, torch.Tensor]:
        """:meth:`encode_images` of this encoder and of the encoders it is built on, keyed by
        fingerprint, with one vision-tower pass per batch (:meth:`forward_pixels_with_bases`);
        ``patches`` adds the patch tokens."""
        batches = self._per_batch(
            frames, lambda pixels: self.forward_pixels_with_bases(pixels, patches)
        )
        if not batches:
            raise EncoderError("frames must hold at least one frame, got an empty batch")
        return {key: torch.cat([b[key].float() for b in batches]) for key in batches[0]}

    def encode_patch_tokens(self, frames: Frames) -> torch.Tensor:
        """The vision tower's last-block patch tokens float32 [B, h, w, C] of uint8 frames."""
        out = [x.float() for x in self._per_batch(
            frames, lambda pixels: self.patches_of(self.multiscale_pixels(pixels)))]
        if not out:
            raise EncoderError("frames must hold at least one frame, got an empty batch")
        return torch.cat(out)

    def encode_text(self, texts: Sequence[str]) -> torch.Tensor:
        """Text embeddings float32 [B, D] of a list of strings."""
        texts = _check_texts(texts)
        tokens = self.tokenize(texts).to(self.device)
        return torch.cat(
            [
                self.forward_tokens(tokens[a : a + self.batch_size]).float()
                for a in range(0, len(tokens), self.batch_size)
            ]
        )

    def multiscale_image_features(self, frames: Frames) -> MultiscaleFeatures:
        """Per-block class tokens of the vision tower and the final image embedding."""
        return self.multiscale_pixels(self.preprocess(frames))

    def multiscale_text_features(self, texts: Sequence[str]) -> MultiscaleFeatures:
        """Per-block end-of-text tokens of the text tower and the final text embedding."""
        return self.multiscale_tokens(self.tokenize(_check_texts(texts)).to(self.device))

    @property
    def preprocessing(self) -> dict[str, Any]:
        return {
            "image_size": list(self.image_size),
            "mean": list(self.mean),
            "std": list(self.std),
            "resize": "shortest-bicubic-antialias+center-crop",
            "precision": self.precision,
        }

    @property
    def fingerprint(self) -> str:
        """Digest of model, weights and preprocessing; stages compare it to skip work."""
        if self._fingerprint is None:
            self._fingerprint = self.compute_fingerprint()
        return self._fingerprint

    def compute_fingerprint(self) -> str:
        """The fingerprint of the weights as they are now, computed afresh (:attr:`fingerprint`
        keeps the first one computed)."""
        return joined_fingerprint(self.describe(), self.preprocessing, state_dict_digest(self))


def _check_texts(texts: Sequence[str]) -> list[str]:
    if isinstance(texts, str) or not all(isinstance(t, str) for t in texts) or not len(texts):
        raise EncoderError(f"texts must be a non-empty list of strings, got {texts!r:.80}")
    return list(texts)


def build_encoder(spec: str | Mapping[str, Any], **overrides: Any) -> Encoder:
    """An encoder from its registry spec (``{"name": "mini_clip", ...}``), checked to be one."""
    from arp_lightning.registry import ENCODERS

    encoder = ENCODERS.build(spec, **overrides)
    if not isinstance(encoder, Encoder):
        kind = type(encoder).__name__
        raise EncoderError(f"encoder spec {spec!r} built a {kind}, not an Encoder")
    return encoder
