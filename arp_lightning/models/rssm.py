"""The recurrent state-space model under ARP-RSSM (RSSM; Hafner et al., 2019, with
DreamerV2's choices for what the paper leaves open, Hafner et al., 2021):

    h_t = GRU(h_{t-1}, [z_{t-1}, a_{t-1}])                   deterministic state
    z_t ~ p(z_t | h_t)                                         prior (dynamics)
    z_t ~ q(z_t | h_t, embed(o_t) [, embed(R_t)])              posterior

The stochastic latent z_t is ``groups`` categoricals of ``classes`` classes each, sampled
with straight-through gradients in training and taken at its mode in eval mode
(deployment), or, with ``latent: gaussian``, the diagonal Gaussian of the RSSM paper the
appendix cites (PlaNet; std = softplus + a floor, as in DreamerV1), sampled with the
reparameterization trick in training and taken at its mean in eval mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from arp_lightning.losses import gaussian_parameters


@dataclass(frozen=True)
class RSSMSizes:
    """The state s_t = (h_t, z_t) and the networks around it.

    Args:
        deter: the GRU state h_t's size (DreamerV2: 600).
        groups, classes: the categorical latent z_t (DreamerV2: 32 x 32).
        latent: ``categorical`` (DreamerV2) or ``gaussian`` (PlaNet: ``groups`` Gaussian
            dims, ``classes`` unused).
        min_std: the Gaussian's std floor (DreamerV1: 0.1).
        hidden: the width of the MLPs (the RSSM's and the heads').
        return_embed: the width of the R_t embedding the posterior reads.
    """

    deter: int = 256
    groups: int = 16
    classes: int = 16
    latent: Literal["categorical", "gaussian"] = "categorical"
    min_std: float = 0.1
    hidden: int = 256
    return_embed: int = 32


class RSSM(nn.Module):
    """The recurrent state-space model: one :meth:`step` per time step, :meth:`observe` over
    windows. The state is ``(h, z)``: h [B, deter], z [B, stoch]: ``groups`` one-hots of
    ``classes`` (categorical, stoch = groups * classes) or ``groups`` Gaussian dims (gaussian).

    The posterior and prior "logits" are the distributions' parameters [B, groups, classes]
    (categorical) or [B, groups, 2] (gaussian: the mean and the pre-softplus std)."""

    def __init__(self, action_dim: int, embed_dim: int, condition_dim: int,
                 sizes: RSSMSizes) -> None:
        super().__init__()
        if sizes.latent not in ("categorical", "gaussian"):
            raise ValueError(f"model.rssm.latent must be 'categorical' or 'gaussian', got "
                             f"'{sizes.latent}'")
        self.groups, self.classes, self.deter = sizes.groups, sizes.classes, sizes.deter
        self.kind, self.min_std = sizes.latent, sizes.min_std
        categorical = sizes.latent == "categorical"
        self.stats = sizes.classes if categorical else 2
        self.stoch = sizes.groups * sizes.classes if categorical else sizes.groups
        out, hidden = sizes.groups * self.stats, sizes.hidden
        self.input = nn.Sequential(nn.Linear(self.stoch + action_dim, hidden), nn.ELU())
        self.gru = nn.GRUCell(hidden, sizes.deter)
        self.prior = nn.Sequential(nn.Linear(sizes.deter, hidden), nn.ELU(),
                                   nn.Linear(hidden, out))
        self.posterior = nn.Sequential(
            nn.Linear(sizes.deter + embed_dim + condition_dim, hidden), nn.ELU(),
            nn.Linear(hidden, out)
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
