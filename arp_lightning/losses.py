"""The paper's training objectives, one plain function per equation.

Every function takes named tensors and returns a scalar loss, so it does not care how
the batch was built.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def arp_dt_loss(
    action_logits: torch.Tensor,
    actions: torch.Tensor,
    return_pred: torch.Tensor | None,
    returns: torch.Tensor,
    mask: torch.Tensor,
    return_weight: float,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """ARP-DT's objective (paper, appendix A): CE(a_hat_t, a*_t) + lambda * MSE(R_hat_t, R_t).

    Behaviour cloning of the expert's discrete action given the return-conditioned
    context (section 3.2, eq. 3), plus the return-prediction auxiliary term of the
    appendix's ARP-DT; ``return_weight`` is lambda (0.001 for Maze, 0.01 for CoinRun, and
    0 or ``return_pred=None`` drops the term for the ablation). Both terms are means over
    the valid (``mask``) steps of the windows.

    Shapes: ``action_logits`` [B, K, A], ``actions`` [B, K] int, ``return_pred`` and
    ``returns`` [B, K], ``mask`` [B, K] bool. Returns the loss and its parts.
    """
    valid = mask.reshape(-1)
    action_ce = F.cross_entropy(
        action_logits.reshape(-1, action_logits.shape[-1])[valid], actions.reshape(-1)[valid]
    )
    parts = {"action_ce": action_ce}
    loss = action_ce
    if return_pred is not None and return_weight > 0:
        return_mse = F.mse_loss(return_pred.reshape(-1)[valid], returns.reshape(-1)[valid])
        parts["return_mse"] = return_mse
        loss = loss + return_weight * return_mse
    return loss, parts


def vip_loss(
    v_first: torch.Tensor,
    v_t: torch.Tensor,
    v_next: torch.Tensor,
    reward: torch.Tensor,
    gamma: float,
) -> torch.Tensor:
    """L_VIP with the instruction as the goal (section 3.3, eq:loss_vip, in VIP's sign convention).

    (1 - gamma) * E[-v(o_1, x)] + log E[exp(-(reward + gamma * v(o_{t+1}, x) - v(o_t, x)))],
    where ``reward`` is 0 on the transition into the goal (the final frame) and -1
    otherwise. The first term raises the start frame's value; the second is a one-step
    TD term in log-mean-exp form. Shapes: all [B]; ``v_first`` may have its own length.
    """
    td = -(reward + gamma * v_next - v_t)
    log_mean_exp = torch.logsumexp(td, dim=0) - torch.log(torch.tensor(float(len(td))))
    return (1.0 - gamma) * (-v_first).mean() + log_mean_exp


def idm_loss(prediction: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """L_IDM = CE(g(f(o_t), f(o_{t+1}), f_txt(x)), a_t) (section 3.3, eq:loss_idm).

    Cross entropy of logits [B, A] against integer actions [B]; for continuous actions
    [B, d] (float), the mean squared error of the predicted action.
    """
    if actions.dtype.is_floating_point:
        return F.mse_loss(prediction, actions)
    return F.cross_entropy(prediction, actions.long())
