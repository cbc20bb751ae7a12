"""A level's layout from its seed: where the cups stand and which colours they have.

Procgen-style levels (section 4): the level seed fixes every random choice, here the
target cup's colour and place inside its region and, when the variant has one, the
distractor's colour and place (at least ``MIN_CUP_DISTANCE`` from the target).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arp_lightning_plugins.envs.pickup_cup.geometry import (
    CUP_AREA_HALF_WIDTH,
    CUP_AREA_NEAR,
    CUP_RADIUS,
    MIN_CUP_DISTANCE,
    TABLE_DEPTH,
)
from arp_lightning_plugins.envs.pickup_cup.variant import CupSpec, PickUpCupVariant
from arp_lightning_plugins.envs.variants import VariantError

MAX_DRAWS = 1000


@dataclass(frozen=True)
class Cup:
    colour: str
    xy: tuple[float, float]  # the centre on the table


@dataclass(frozen=True)
class Layout:
    seed: int
    target: Cup
    distractor: Cup | None


def region_x(region: tuple[float, float]) -> tuple[float, float]:
    """The depth range ``[x0, x1]`` (metres) of a region of the cup area."""
    return (CUP_AREA_NEAR + region[0] * TABLE_DEPTH, CUP_AREA_NEAR + region[1] * TABLE_DEPTH)


def border_x(fraction: float) -> float:
    """The depth (metres) of the border line at ``fraction`` of the cup area."""
    return CUP_AREA_NEAR + fraction * TABLE_DEPTH


def _draw_xy(spec: CupSpec, rng: np.random.Generator) -> tuple[float, float]:
    """A centre with the whole cup inside the region and the cup area."""
    x0, x1 = region_x(spec.region)
    x = rng.uniform(x0 + CUP_RADIUS, x1 - CUP_RADIUS)
    y = rng.uniform(-CUP_AREA_HALF_WIDTH + CUP_RADIUS, CUP_AREA_HALF_WIDTH - CUP_RADIUS)
    return float(x), float(y)


def sample_layout(variant: PickUpCupVariant, seed: int) -> Layout:
    """The layout of level ``seed``."""
    rng = np.random.default_rng(seed)
    target = Cup(str(rng.choice(variant.target.colours)), _draw_xy(variant.target, rng))
    if variant.distractor is None:
        return Layout(seed, target, None)
    colour = str(rng.choice(variant.distractor.colours))
    for _ in range(MAX_DRAWS):
        xy = _draw_xy(variant.distractor, rng)
        if np.hypot(xy[0] - target.xy[0], xy[1] - target.xy[1]) >= MIN_CUP_DISTANCE:
            return Layout(seed, target, Cup(colour, xy))
    raise VariantError(f"pickup_cup level {seed}: no place for the distractor at least "
                       f"{MIN_CUP_DISTANCE} m from the target in {MAX_DRAWS} draws; widen "
                       "distractor.region")
