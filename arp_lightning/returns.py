"""ARP's return, in one place (paper, sections 3.1-3.2).

Labelling (``arp label``) shifts the per-step rewards by the training store's minimum m
(:func:`min_normalized`), sums them into returns-to-go (:func:`returns_to_go`, eq. 2) and
divides by a scale (:func:`auto_return_scale`): m and the scale come from the training store
(:func:`return_normalization`) and make every store's returns (:func:`normalized_returns`).
Deployment starts from a target return, a quantile of the dataset's episode returns
(:func:`target_return`), and after acting on o_t subtracts the reward measured online,
normalized as the labels were (:func:`next_return`, :func:`return_decrement`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from arp_lightning.store import TrajectoryStore


def min_normalized(rewards: np.ndarray, offset: float) -> np.ndarray:
    """r_t - m: rewards shifted by the training store's minimum, so all are >= 0 there."""
    return (rewards.astype(np.float64) - offset).astype(np.float32)


def returns_to_go(rewards: np.ndarray, offsets: np.ndarray, gamma: float = 1.0) -> np.ndarray:
    """R_t = sum_{i >= t} gamma^(i - t) r_i within each episode (paper eq. 2; gamma = 1 there)."""
    out = np.empty(len(rewards), np.float64)
    for a, b in zip(offsets[:-1], offsets[1:], strict=True):
        r = rewards[a:b].astype(np.float64)
        if gamma == 1.0:
            out[a:b] = np.cumsum(r[::-1])[::-1]
            continue
        acc = 0.0
        for t in range(len(r) - 1, -1, -1):
            acc = r[t] + gamma * acc
            out[a + t] = acc
    return out.astype(np.float32)


def auto_return_scale(returns: np.ndarray) -> float:
    """The smallest power of ten at least as large as every |R_t| (1 for all-zero returns)."""
    peak = float(np.max(np.abs(returns))) if len(returns) else 0.0
    return 10.0 ** math.ceil(math.log10(peak)) if peak > 0 else 1.0


def return_normalization(train_rewards: np.ndarray, offsets: np.ndarray, gamma: float,
                         subtract_min: bool, return_scale: float | None,
                         subtract_max: bool = False) -> tuple[float, float]:
    """A label's m and scale: m the training store's minimum reward (``subtract_min``), its
    maximum (``subtract_max``: every r - m <= 0, so a return falls with each step to go
    instead of counting them up), else 0; the scale ``return_scale``, else the smallest power
    of ten over the training store's shifted returns-to-go (``offsets``: its episodes)."""
    offset = (float(train_rewards.min()) if subtract_min
              else float(train_rewards.max()) if subtract_max else 0.0)
    scale = return_scale or auto_return_scale(
        returns_to_go(min_normalized(train_rewards, offset), offsets, gamma))
    return offset, scale


def normalized_returns(rewards: np.ndarray, offsets: np.ndarray, offset: float, scale: float,
                       gamma: float) -> np.ndarray:
    """The label's returns: R_t = sum_{i >= t} gamma^(i - t) (r_i - m) / scale, in the units
    deployment subtracts (:func:`return_decrement`) from."""
    return returns_to_go(min_normalized(rewards, offset), offsets, gamma) / scale


def target_return(store: TrajectoryStore, label: str, quantile: float) -> float:
    """The ``quantile`` of the dataset's episode returns R_0 (in the label's units)."""
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile must be in [0, 1], got {quantile}")
    initial = store.read(f"labels/{label}/return")[store.offsets[:-1]]
    return float(np.quantile(initial, quantile))


def mean_reward(store: TrajectoryStore, label: str) -> float:
    """The mean per-step reward r_t of the label over the dataset (in the reward's units)."""
    return float(np.mean(store.read(f"labels/{label}/reward")))


def return_decrement(reward: torch.Tensor | np.ndarray, attrs: dict[str, Any]):
    """(r_t - m) / scale: what deployment subtracts from the return after observing r_t."""
    return (reward - float(attrs["reward_offset"])) / float(attrs["return_scale"])


def next_return(
    current: torch.Tensor, reward: torch.Tensor, label_attrs: Mapping[str, Any]
) -> torch.Tensor:
    """R_{t+1} = R_t - (r_t - m) / scale: the online return update of deployment."""
    return current - return_decrement(reward, label_attrs)
