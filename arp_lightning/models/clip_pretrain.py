"""Contrastive pretraining of the mini-CLIP on the synthetic captioned corpus.

``arp fit --config configs/pretrain/mini_clip.yaml`` trains an open_clip architecture from
scratch (built through the encoder registry's ``open_clip`` plugin, so it uses the encoder's
own preprocessing) with open_clip's symmetric InfoNCE loss (:class:`open_clip.ClipLoss`) on
batches of whole scene groups (:mod:`arp_lightning.corpus`: the same layout with the
agent at graded distances, hard negatives for one another). Validation reports held-out
image-to-text retrieval (R@1, R@5; a caption counts as found when its text equals the
scene's caption) and a progress probe: per held-out group, the Spearman correlation between
an image's similarity to "collect the <focus object>" ("pick up the <focus object>" on a table)
and minus the agent's distance to it (the stages still to go), per domain and averaged.
Two auxiliary losses teach the patch tokens what is where: the agent-locating loss (which
patch holds the agent) and, from mini-CLIP v4, the dense grounding loss (each patch's
joint-space embedding against the texts of every region name of the corpus, labelled from
what the scene's pixels show; :class:`~arp_lightning.corpus.scene.Regions`). Validation
then also reports the patch-semantics probe: the share of held-out object patches that rank
in the top 5 of their frame's patches for their own name.

At the end of fitting the weights are exported as an open_clip state dict, with the locating
head beside it, that the ``mini_clip`` encoder loads (``checkpoint: <path>``); a killed run
resumes from its last step checkpoint with ``--ckpt_path last``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from open_clip import ClipLoss
from safetensors.torch import load_file, save_file
from torchmetrics.functional import spearman_corrcoef
from torchmetrics.retrieval import RetrievalHitRate

from arp_lightning.atomic import atomic_path, write_json_atomic
from arp_lightning.corpus import (
    FRAME_SIZE,
    GOAL_TEXT,
    REGION_TEXTS,
    group_caption,
    scene_group_facts,
)
from arp_lightning.data.captioned_scenes import SceneBatch
from arp_lightning.encoder import build_encoder
from arp_lightning.grounding import LOCATOR_PREFIX, agent_centred_pool, patch_embeddings
from arp_lightning.losses import agent_locating_loss, patch_grounding_loss
from arp_lightning.models.hyperparameters import as_group, save_plain_hyperparameters
from arp_lightning.models.schedule import Optimization

RECALL_AT = (1, 5)
PROBE_GROUPS, PROBE_GROUP_SIZE = 64, 8
PATCH_TOP_K = 5
CLIP_OPTIMIZATION = Optimization(lr=1e-3, weight_decay=0.1, warmup_steps=50)


class ProgressProbe(NamedTuple):
    frames: torch.Tensor  # uint8 [G, K, H, W, 3]
    goal_texts: list[str]  # [G]
    steps: torch.Tensor  # float [G, K]
    domains: list[str]  # [G]
    captions: list[list[str]]  # [G][K]


def progress_probe(seed: int, groups: int = PROBE_GROUPS, size: int = PROBE_GROUP_SIZE,
                   frame_size: int = FRAME_SIZE):
    """Held-out groups as (frames [G, K, H, W, 3], each domain's goal text for the focus
    (:data:`~arp_lightning.corpus.GOAL_TEXT`: "collect the <focus>", "pick up the
    <focus>") [G], agent steps to the focus [G, K], domains [G], the members' captions
    [G][K]); groups whose focus is out of reach are left out."""
    frames, texts, steps, domains, captions = [], [], [], [], []
    for g in range(groups):
        members = scene_group_facts(seed, g, size, frame_size)
        facts = members[0][1]
        distance = [m[1].steps[facts.focus] for m in members]
        if min(distance) < 0 or len(set(distance)) < 2:
            continue
        frames.append(np.stack([m[0] for m in members]))
        texts.append(GOAL_TEXT[facts.domain].format(facts.objects[facts.focus].name))
        steps.append(distance)
        domains.append(facts.domain)
        captions.append([group_caption(seed, g, k, f) for k, (_, f) in enumerate(members)])
    return ProgressProbe(torch.from_numpy(np.stack(frames)), texts,
                         torch.tensor(steps, dtype=torch.float32), domains, captions)


def image_to_text_retrieval(
    image_emb: torch.Tensor, text_emb: torch.Tensor, texts: list[str], top_k: int
) -> torch.Tensor:
    """R@k: the share of images whose own caption (by text) is among the k most similar."""
    n = len(texts)
    sims = image_emb @ text_emb.T
    ids = {t: i for i, t in enumerate(dict.fromkeys(texts))}
    caption_ids = torch.tensor([ids[t] for t in texts])
    relevant = caption_ids[:, None] == caption_ids[None, :]
    indexes = torch.arange(n)[:, None].expand(n, n)
    metric = RetrievalHitRate(top_k=top_k)
    return metric(sims.flatten().float(), relevant.flatten(), indexes=indexes.flatten())


def patch_top_k(patch_emb: torch.Tensor, text_emb: torch.Tensor, labels: torch.Tensor,
                things: torch.Tensor, k: int = PATCH_TOP_K) -> torch.Tensor:
    """The patch-semantics probe: per patch that shows a thing, whether it ranks among the
    ``k`` patches of its frame most similar to the text of what it shows. ``patch_emb``
    [N, P, D] and ``text_emb`` [V, D] unit, ``labels`` [N, P] into the texts, ``things``
    [N, P]; bool [number of thing patches]."""
    frame, patch = torch.nonzero(things, as_tuple=True)
    sims = (patch_emb[frame] * text_emb[labels[frame, patch]][:, None, :]).sum(-1)  # [M, P]
    own = sims[torch.arange(len(frame)), patch]
    return (sims > own[:, None]).sum(1) < k


class MiniClipPretrain(L.LightningModule):
    """CLIP pretraining (open_clip's ClipLoss) of the open_clip model of an encoder spec with
    random weights (default: the ``mini_clip`` architecture) or continued from exported ones,
    plus ``locate_weight`` * the agent-locating loss and ``ground_weight`` * the dense
    grounding loss (patches that show stuff weighted ``stuff_weight``). ``centred_width``:
    the width in patches of the agent-centred embedding the probes also measure. ``optim``:
    AdamW (weight decay on the weight matrices only) with linear warmup and cosine decay."""

    def __init__(
        self,
        encoder: dict | None = None,
        optim: Optimization = CLIP_OPTIMIZATION,
        seed: int = 0,
        export_path: str | None = None,
        probe_seed: int = 2,
        probe_groups: int = PROBE_GROUPS,
        init_weights: str | None = None,
        locate_weight: float = 0.0,
        ground_weight: float = 0.0,
        stuff_weight: float = 0.2,
        centred_width: float = 2.0,
    ) -> None:
        super().__init__()
        save_plain_hyperparameters(self)
        self.optim = as_group(Optimization, optim)
        spec = dict(encoder or {"name": "mini_clip", "checkpoint": None})
        self.encoder = build_encoder(spec, seed=seed)
        # The locating head reads one logit per patch token; exported beside the weights.
        self.locator = torch.nn.Linear(self.encoder.model.visual.transformer.width, 1)
        if init_weights is not None:  # continued pretraining from exported weights
            state, locator = load_open_clip_weights(init_weights)
            self.encoder.model.load_state_dict(state)
            if locator:
                self.locator.load_state_dict(locator)
        self.encoder.model.train().requires_grad_(True)
        self.loss = ClipLoss()
        self._val: list[tuple[torch.Tensor, torch.Tensor, list[str]]] = []
        self._val_patch_hits: list[torch.Tensor] = []
        self._probe = None

    def features(self, frames: torch.Tensor, texts: list[str], patches: bool = False):
        """Unit image and text embeddings through the encoder's own preprocessing; with
        ``patches`` also the unit patch embeddings [B, P, D] and the locating head's logits
        [B, h, w]."""
        model = self.encoder.model
        pixels = self.encoder.preprocess(frames.to(self.device))
        text_emb = model.encode_text(self.encoder.tokenize(texts).to(self.device), normalize=True)
        if not patches:
            return model.encode_image(pixels, normalize=True), text_emb
        features = self.encoder.multiscale_pixels(pixels)
        patch_emb = F.normalize(patch_embeddings(model.visual, features.patches), dim=-1)
        return (F.normalize(features.final, dim=-1), text_emb, patch_emb.flatten(1, 2),
                self.locator(features.patches).squeeze(-1))

    def region_text_embeddings(self) -> torch.Tensor:
        """Unit text embeddings [V, D] of :data:`REGION_TEXTS`."""
        tokens = self.encoder.tokenize(list(REGION_TEXTS)).to(self.device)
        return self.encoder.model.encode_text(tokens, normalize=True)

    def training_step(self, batch: SceneBatch, batch_idx: int) -> torch.Tensor:
        h, n = self.hparams, len(batch.texts)
        logit_scale = self.encoder.model.logit_scale.exp()
        if h.locate_weight <= 0 and h.ground_weight <= 0:
            image_emb, text_emb = self.features(batch.frames, batch.texts)
            loss = self.loss(image_emb, text_emb, logit_scale)
            self.log("train/loss", loss, prog_bar=True, batch_size=n)
            self.log("train/logit_scale", logit_scale, batch_size=n)
            return loss
        image_emb, text_emb, patch_emb, agent_logits = self.features(batch.frames, batch.texts,
                                                                     patches=True)
        parts = {"contrastive_loss": self.loss(image_emb, text_emb, logit_scale)}
        loss = parts["contrastive_loss"]
        if h.locate_weight > 0:
            parts["locating_loss"] = agent_locating_loss(agent_logits, batch.agent_pixels,
                                                         tuple(batch.frames.shape[1:3]))
            loss = loss + h.locate_weight * parts["locating_loss"]
        if h.ground_weight > 0:
            weights = torch.where(batch.patch_things, 1.0, h.stuff_weight)
            parts["grounding_loss"] = patch_grounding_loss(
                patch_emb, self.region_text_embeddings(), batch.patch_labels, weights,
                logit_scale)
            loss = loss + h.ground_weight * parts["grounding_loss"]
        for name, value in parts.items():
            self.log(f"train/{name}", value, batch_size=n)
        self.log("train/loss", loss, prog_bar=True, batch_size=n)
        self.log("train/logit_scale", logit_scale, batch_size=n)
        return loss

    def on_train_batch_end(self, outputs, batch, batch_idx: int) -> None:
        with torch.no_grad():  # CLIP clamps the learned temperature at 100
            self.encoder.model.logit_scale.clamp_(0, torch.log(torch.tensor(100.0)))

    def validation_step(self, batch: SceneBatch, batch_idx: int) -> None:
        image_emb, text_emb, patch_emb, _ = self.features(batch.frames, batch.texts, patches=True)
        self._val.append((image_emb.cpu(), text_emb.cpu(), batch.texts))
        self._val_patch_hits.append(patch_top_k(
            patch_emb, self.region_text_embeddings(), batch.patch_labels.to(self.device),
            batch.patch_things.to(self.device)).cpu())
        loss = self.loss(image_emb, text_emb, self.encoder.model.logit_scale.exp())
        self.log("val/loss", loss, batch_size=len(batch.texts))

    def on_validation_epoch_end(self) -> None:
        image_emb = torch.cat([v[0] for v in self._val])
        text_emb = torch.cat([v[1] for v in self._val])
        texts = [t for v in self._val for t in v[2]]
        self._val.clear()
        for k in RECALL_AT:
            self.log(f"val/R@{k}", image_to_text_retrieval(image_emb, text_emb, texts, k),
                     prog_bar=True)
        self.log(f"val/patch_top{PATCH_TOP_K}", torch.cat(self._val_patch_hits).float().mean(),
                 prog_bar=True)
        self._val_patch_hits.clear()
        progress, centred, in_group = self.probe_metrics()
        self.log("val/progress_spearman", torch.stack(list(progress.values())).mean(),
                 prog_bar=True)
        self.log("val/progress_spearman_centred", torch.stack(list(centred.values())).mean(),
                 prog_bar=True)
        for domain in progress:
            self.log(f"val/progress_spearman/{domain}", progress[domain])
            self.log(f"val/progress_spearman_centred/{domain}", centred[domain])
            self.log(f"val/group_R@1/{domain}", in_group[domain])

    @torch.no_grad()
    def probe_metrics(self) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor],
                                     dict[str, torch.Tensor]]:
        """Per domain, over held-out groups: the mean Spearman(sim(image, goal text), -steps)
        of the global embedding and of the agent-centred pool of the patch embeddings
        (width ``centred_width``, the locating head's distribution), and the in-group R@1 (an
        image's own caption is the most similar of its group's: chance 1 / K; it says whether
        the image embedding sees where the agent is)."""
        if self._probe is None:
            self._probe = progress_probe(self.hparams.probe_seed, self.hparams.probe_groups)
        probe = self._probe
        g, k = probe.steps.shape
        captions = [c for group in probe.captions for c in group]
        image_emb, text_emb, patch_emb, agent_logits = self.features(
            probe.frames.flatten(0, 1), probe.goal_texts + captions, patches=True)
        grid = agent_logits.shape[1:]
        centred = agent_centred_pool(patch_emb.unflatten(1, grid), agent_logits,
                                     self.hparams.centred_width)
        image_emb = image_emb.view(g, k, -1).cpu()
        centred = F.normalize(centred, dim=-1).view(g, k, -1).cpu()
        goal_emb, caption_emb = text_emb[:g].cpu(), text_emb[g:].view(g, k, -1).cpu()

        def spearman(embeddings: torch.Tensor) -> torch.Tensor:
            sims = (embeddings * goal_emb[:, None]).sum(-1)
            return torch.stack([spearman_corrcoef(s, -d) for s, d in zip(sims, probe.steps,
                                                                          strict=True)])

        rho, rho_centred = spearman(image_emb), spearman(centred)
        hits = torch.stack([image_to_text_retrieval(i, c, t, 1) for i, c, t in
                            zip(image_emb, caption_emb, probe.captions, strict=True)])
        by_domain = {d: [i for i, x in enumerate(probe.domains) if x == d]
                     for d in dict.fromkeys(probe.domains)}
        return ({d: rho[i].mean() for d, i in by_domain.items()},
                {d: rho_centred[i].mean() for d, i in by_domain.items()},
                {d: hits[i].mean() for d, i in by_domain.items()})

    def configure_optimizers(self):
        decay = [p for n, p in self.named_parameters() if p.ndim >= 2 and "embedding" not in n]
        rest = [p for n, p in self.named_parameters() if not (p.ndim >= 2 and "embedding" not in n)]
        # fused: the unfused CPU step over the 4.7 M-entry token table cost 8x more
        optimizer = torch.optim.AdamW(
            [{"params": decay, "weight_decay": self.optim.weight_decay},
             {"params": rest, "weight_decay": 0.0}], lr=self.optim.lr, fused=True,
        )
        total = max(int(self.trainer.estimated_stepping_batches), 1)
        warmup = min(self.optim.warmup_steps, max(total - 1, 0))
        schedule = torch.optim.lr_scheduler.SequentialLR(
            optimizer,
            [torch.optim.lr_scheduler.LinearLR(optimizer, 1e-3, 1.0, max(warmup, 1)),
             torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, max(total - warmup, 1))],
            milestones=[warmup],
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    def on_fit_end(self) -> None:
        if self.hparams.export_path and self.trainer.is_global_zero:
            export_open_clip_weights(self.encoder.model, self.hparams.export_path,
                                     locator=self.locator)
            metrics = {k: float(v) for k, v in self.trainer.callback_metrics.items()}
            write_record(self.hparams.export_path, dict(self.hparams), self.global_step, metrics)


def export_open_clip_weights(model: torch.nn.Module, path: str | os.PathLike,
                             locator: torch.nn.Module | None = None) -> Path:
    """Save an open_clip state dict (safetensors, or a ``weights_only``-safe ``torch.save``
    file for other suffixes) with the agent-locating head's weights under
    ``agent_locator.``, atomically."""
    path = Path(path)
    state = dict(model.state_dict())
    if locator is not None:
        state |= {LOCATOR_PREFIX + k: v for k, v in locator.state_dict().items()}
    state = {k: v.detach().cpu().contiguous() for k, v in state.items()}
    with atomic_path(path) as partial:
        if path.suffix == ".safetensors":
            save_file(state, partial)
        else:
            torch.save(state, partial)
    print(f"mini-CLIP weights exported to {path}")
    return path


def load_open_clip_weights(path: str | os.PathLike
                           ) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
    """An exported open_clip state dict (safetensors or a ``torch.save`` file) and the
    locating head's weights in it ({} if it has none)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model.init_weights: {path} not found")
    if path.suffix == ".safetensors":
        state = load_file(path)
    else:
        state = torch.load(path, map_location="cpu", weights_only=True)
    locator = {k[len(LOCATOR_PREFIX):]: state.pop(k) for k in list(state)
               if k.startswith(LOCATOR_PREFIX)}
    return state, locator


def write_record(weights: str | os.PathLike, config: dict, steps: int,
                 metrics: dict[str, float]) -> Path:
    """Beside exported weights, ``<name>.json``: the fingerprint of the encoder they make
    (the config's encoder spec with ``checkpoint`` set to them), the pretraining config, the
    steps taken and the last metrics."""
    weights = Path(weights)
    spec = dict(config["encoder"] or {"name": "mini_clip"}) | {"checkpoint": str(weights)}
    record = {"weights": weights.name, "bytes": weights.stat().st_size,
              "fingerprint": build_encoder(spec).fingerprint, "steps": steps,
              "config": config, "metrics": metrics}
    return write_json_atomic(weights.with_suffix(".json"), record)
