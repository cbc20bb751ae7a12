"""What ARP-RSSM shows in TensorBoard on a validation batch (DESIGN.md, "Who uses it").

- ``val/frames_reconstruction_open_loop``: per window, three rows over its last steps: the
  frames o_t, their reconstructions from the posterior state, and open-loop predictions
  (the first half of the window's steps observed, the rest imagined by the prior from the
  expert's actions), decoded.
- ``val/return_prediction``: the return decoder's R_hat_t against the labels R_t.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torchvision.utils import make_grid


@torch.no_grad()
def log_predictions(model: Any, writer: Any, batch: Mapping[str, torch.Tensor],
                    out: Mapping[str, torch.Tensor], step: int, windows: int = 4,
                    max_steps: int = 12) -> None:
    """Log both figures for the longest ``windows`` windows of ``batch`` (``out`` is the
    model's output on it); at most ``max_steps`` steps per row."""
    mask = batch["mask"]
    chosen = mask.sum(1).argsort(descending=True, stable=True)[:windows]
    m = mask[chosen]
    valid = m.sum(1, keepdim=True)
    observed = m & (m.cumsum(1) <= (valid // 2).clamp(min=1))
    frames, returns, actions = (batch[k][chosen] for k in ("frames", "returns", "actions"))
    open_loop = model(frames, returns, actions, m, posterior=observed)["features"]
    n = min(int(valid.min()), max_steps)

    def decoded(features: torch.Tensor) -> torch.Tensor:
        pixels = model.decoder(features[:, -n:].flatten(0, 1)) + 0.5
        return pixels.clamp(0, 1).unflatten(0, (len(chosen), n))

    truth = frames[:, -n:, -1].movedim(-1, -3).float() / 255.0
    rows = torch.stack([truth, decoded(out["features"][chosen]), decoded(open_loop)], 1)
    writer.add_image("val/frames_reconstruction_open_loop",
                     make_grid(rows.flatten(0, 2), nrow=n, pad_value=1.0), step)
    if "return_pred" in out:
        writer.add_figure("val/return_prediction",
                          return_figure(out["return_pred"][mask], batch["returns"][mask]), step)


def return_figure(prediction: torch.Tensor, label: torch.Tensor):
    """A scatter of R_hat_t against R_t with the diagonal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, y = label.float().cpu().numpy(), prediction.float().cpu().numpy()
    fig, ax = plt.subplots(figsize=(4, 4), dpi=100)
    ax.scatter(x, y, s=6, alpha=0.6)
    low, high = float(min(x.min(), y.min())), float(max(x.max(), y.max()))
    ax.plot([low, high], [low, high], color="grey", linewidth=1)
    ax.set_xlabel("label R_t")
    ax.set_ylabel("predicted R_hat_t")
    fig.tight_layout()
    return fig
