"""A synthetic captioned corpus for pretraining the mini-CLIP (stands in for web pretraining).

Scenes in three visual domains, by generators of the corpus's own, never from a task's levels
or demonstrations: top-down mazes with a mouse (:mod:`.topdown`) and side-view platformer
windows with a runner (:mod:`.platformer`), drawn with the shared asset module
(:mod:`arp_lightning.assets`) with objects of every shape and colour it knows, and tabletop
scenes with a Panda gripper, cups, blocks and balls of every colour, rendered by pybullet
(:mod:`.tabletop`); all captioned by the grammar of :mod:`.captions`.

Scenes come in **groups**: one layout with the agent at :data:`GROUP_SIZE` positions at graded
distances from one object (on a table: the gripper at graded stages of picking it up), each
with its own caption. A batch of whole groups holds hard negatives that differ only in where
the agent is, so the contrastive loss cannot be met by naming the objects alone (what the
pilots of ``shared/PILOTS.md`` found the model did).

Group ``g`` of a corpus with seed ``s`` depends only on ``(s, g)``, so the corpus needs no
storage and held-out scenes come from another seed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from arp_lightning.corpus import platformer, tabletop, topdown
from arp_lightning.corpus.captions import caption
from arp_lightning.corpus.scene import Facts

FRAME_SIZE = 64
GROUP_SIZE = 4
DOMAINS = {"top-down": (topdown, 0.4), "side-view": (platformer, 0.3), "tabletop": (tabletop, 0.3)}
# What the progress probe asks of each domain's focus object (never a task's instruction).
GOAL_TEXT = {"top-down": "collect the {}", "side-view": "collect the {}",
             "tabletop": "pick up the {}"}
# Every name a pixel of a corpus scene can have (Regions): the dense grounding's classes.
REGION_TEXTS = tuple(sorted(set().union(*(m.region_texts() for m, _ in DOMAINS.values()))))


def scene_group_facts(seed: int, group: int, size: int = GROUP_SIZE,
                      frame_size: int = FRAME_SIZE) -> list[tuple[np.ndarray, Facts]]:
    """Group ``group``: ``size`` (uint8 frame [H, W, 3], facts) of one layout; the facts
    hold where the agent is drawn and what each pixel shows (:class:`Regions`)."""
    rng = np.random.default_rng([seed, group])
    names = list(DOMAINS)
    module = DOMAINS[names[int(rng.choice(len(names), p=[w for _, w in DOMAINS.values()]))]][0]
    layout = module.sample_layout(rng)
    focus = int(rng.integers(len(layout.objects)))
    out = []
    for k, position in enumerate(module.graded_positions(layout, focus, size, rng)):
        pose = module.pose(np.random.default_rng([seed, group, k, 1]))
        facts = dataclasses.replace(module.facts(layout, position, focus),
                                    agent_pixel=module.agent_pixel(layout, position, frame_size),
                                    regions=module.regions(layout, position, frame_size, **pose))
        out.append((module.draw(layout, position, frame_size, **pose), facts))
    return out


def group_caption(seed: int, group: int, k: int, facts: Facts) -> str:
    """The caption of member ``k`` of group ``group`` (its own random stream)."""
    return caption(facts, np.random.default_rng([seed, group, k]))


def scene_group(seed: int, group: int, size: int = GROUP_SIZE,
                frame_size: int = FRAME_SIZE) -> list[tuple[np.ndarray, str]]:
    """Group ``group``: ``size`` (uint8 frame [H, W, 3], caption) of one layout."""
    return [(frame, group_caption(seed, group, k, facts))
            for k, (frame, facts) in enumerate(scene_group_facts(seed, group, size, frame_size))]


def captioned_scene(seed: int, index: int, frame_size: int = FRAME_SIZE) -> tuple[np.ndarray, str]:
    """Scene ``index`` of the corpus with ``seed``: a group of one (for held-out retrieval)."""
    return scene_group(seed, index, 1, frame_size)[0]
