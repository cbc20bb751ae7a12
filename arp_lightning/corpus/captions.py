"""The caption grammar: what is in the scene, graded relations, and goal-reaching phrases.

Every clause is true of the scene. The one design choice that shapes rewards is how often
a caption says the agent is *reaching* an object: with probability
:func:`goal_phrase_probability` of the agent's path distance to it, a clause is a
goal-reaching phrase ("the mouse is about to collect the red key"), otherwise a graded
description ("the red key is seven steps away from the mouse", "... far from ...").
Contrastive training estimates the pointwise mutual information of image and text
(van den Oord et al. 2018, section 2.3; Poole et al. 2019), so an image's similarity to
"collect the <object>" then falls about linearly with the log of that probability, that is
with the distance, which is what a reward that tracks progress needs. The phrases are
generic over every object, colour and agent; none is a task's instruction.
"""

from __future__ import annotations

import math

import numpy as np

from arp_lightning.corpus.scene import Facts, direction, references

GOAL_PROBABILITY_AT_ONE_STEP = 0.8
GOAL_DISTANCE_SCALE = 8.0  # steps over which the goal-phrase probability falls by e

INVENTORY = {
    "top-down": ("a maze with {things}", "{things} in a maze", "a top-down view of {things}"),
    "side-view": ("a platformer level with {things}", "{things} on platforms",
                  "a side view of {things}"),
    "tabletop": ("a table with {things}", "{things} on a table",
                 "a robot arm over a table with {things}"),
}
GOAL_PHRASES = (
    "the {agent} is about to collect the {ref}", "the {agent} is collecting the {ref}",
    "the {agent} reaches the {ref}", "the {agent} has almost reached the {ref}",
    "the {agent} will soon collect the {ref}", "the {agent} gets to the {ref}",
    "the {ref} is collected by the {agent}", "the {agent} reaches the goal, the {ref}",
)
GOAL_PHRASES_BY_DOMAIN = {
    "top-down": ("the {agent} navigates the maze to collect the {ref}",),
    "side-view": ("the {agent} jumps to collect the {ref}",),
}
NEXT_TO = ("the {agent} is right next to the {ref}", "the {ref} is beside the {agent}")
STEPS_AWAY = ("the {ref} is {n} steps away from the {agent}",
              "the {agent} is {n} steps from the {ref}")
CLOSE = ("the {agent} is close to the {ref}", "the {ref} is near the {agent}")
SOME_WAY = ("the {agent} is a few steps from the {ref}", "the {ref} is some way from the {agent}")
FAR = ("the {agent} is far from the {ref}", "the {ref} is far away from the {agent}")
CANNOT_REACH = ("the {agent} cannot reach the {ref}", "the {ref} is walled off from the {agent}")
OUT_OF_SIGHT = ("the {ref} is out of sight {side}", "the {agent} cannot see the {ref} yet")
DIRECTION = ("the {ref} is {d} the {agent}",)
BETWEEN = ("the {ref} is {d} the {other}",)
HAZARD = ("the {agent} is close to {a_hazard}", "there is {a_hazard} near the {agent}")
# Tabletop scenes grade the stages of picking an object up (steps: 1 lifted, 2 held on the
# table, 3 the gripper right above it, 4 anywhere else), with the same goal-phrase design.
TABLETOP_GOAL_PROBABILITY = {1: 0.8, 2: 0.4, 3: 0.12, 4: 0.02}
TABLETOP_GOAL_PHRASES = (
    "the {agent} picks up the {ref}", "the robotic arm lifts the {ref} off the table",
    "the {ref} is lifted off the surface", "the {ref} is grasped and lifted",
    "the robot arm has picked up the {ref}", "the {agent} grasps the {ref} and lifts it",
    "the {ref} is picked up by the robotic arm",
)
TABLETOP_STAGES = {
    1: ("the {agent} holds the {ref} up in the air", "the {ref} is in the air above the table"),
    2: ("the {agent} holds the {ref} on the table", "the fingers are closed around the {ref}",
        "the {ref} is in the {agent}, still on the table"),
    3: ("the {agent} is right above the {ref}", "the open {agent} is over the {ref}",
        "the {agent} is about to grasp the {ref}"),
    4: ("the {agent} is far from the {ref}", "the {ref} stands on the table, away from the {agent}",
        "the {agent} is not near the {ref}"),
}
# In a picture of a table, up and down in the frame are behind and in front.
TABLETOP_DIRECTIONS = {"above": "behind", "below": "in front of"}
NUMBERS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine",
           "ten", "eleven", "twelve")


def goal_phrase_probability(steps: int) -> float:
    """P(a clause about an object reachable in ``steps`` steps says the agent reaches it)."""
    if steps < 1:
        return 0.0
    return GOAL_PROBABILITY_AT_ONE_STEP * math.exp(-(steps - 1) / GOAL_DISTANCE_SCALE)


def article(name: str) -> str:
    return ("an " if name[0] in "aeiou" else "a ") + name


def listing(names: list[str]) -> str:
    items = [article(n) for n in names]
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    return str(options[int(rng.integers(len(options)))])


def name(objects, obj, rng: np.random.Generator) -> str:
    """One unambiguous way to name ``obj``: its full name half the time, else any of its
    :func:`~arp_lightning.corpus.scene.references`. Every clause names objects this
    way, so no reference (the bare "coin" of an instruction) goes with objects out of sight
    more than with objects in view."""
    refs = references(objects, obj)
    return refs[0] if rng.random() < 0.5 else pick(rng, tuple(refs))


def inventory(facts: Facts, rng: np.random.Generator) -> str:
    """What the frame shows, in reading order: the visible objects, hazards and the agent."""
    shown = sorted((o for o, v in zip(facts.objects, facts.visible, strict=True) if v),
                   key=lambda o: o.cell)
    names = [name(facts.objects, o, rng) for o in shown] + list(facts.hazards) + [facts.agent]
    return pick(rng, INVENTORY[facts.domain]).format(things=listing(names))


def relation_to_agent(facts: Facts, i: int, rng: np.random.Generator) -> str:
    """One clause about object ``i`` and the agent: a goal-reaching phrase with
    :func:`goal_phrase_probability`, else a graded description of where it is."""
    steps, ref = facts.steps[i], name(facts.objects, facts.objects[i], rng)
    fill = {"agent": facts.agent, "ref": ref}
    if facts.domain == "tabletop":
        return relation_to_gripper(facts, i, fill, rng)
    if rng.random() < goal_phrase_probability(steps):
        return pick(rng, GOAL_PHRASES + GOAL_PHRASES_BY_DOMAIN[facts.domain]).format(**fill)
    if steps < 0:
        return pick(rng, CANNOT_REACH).format(**fill)
    if not facts.visible[i] and rng.random() < 0.5:
        side = facts.directions[i].removesuffix(" of")  # "to the left", "above", ...
        return pick(rng, OUT_OF_SIGHT).format(side=side, **fill)
    if rng.random() < 0.3:
        return pick(rng, DIRECTION).format(d=facts.directions[i], **fill)
    if steps == 1:
        return pick(rng, NEXT_TO).format(**fill)
    if steps < len(NUMBERS) and rng.random() < 0.5:
        return pick(rng, STEPS_AWAY).format(n=NUMBERS[steps], **fill)
    grade = CLOSE if steps <= 4 else SOME_WAY if steps <= 10 else FAR
    return pick(rng, grade).format(**fill)


def relation_to_gripper(facts: Facts, i: int, fill: dict[str, str],
                        rng: np.random.Generator) -> str:
    """The tabletop clause about object ``i``: a pick-up phrase with
    :data:`TABLETOP_GOAL_PROBABILITY` of its stage, else a description of the stage (or,
    for an object the gripper is away from, sometimes where it is)."""
    steps = facts.steps[i]
    if rng.random() < TABLETOP_GOAL_PROBABILITY[steps]:
        return pick(rng, TABLETOP_GOAL_PHRASES).format(**fill)
    if steps == 4 and rng.random() < 0.3:
        return pick(rng, DIRECTION).format(d=seen_as(facts, facts.directions[i]), **fill)
    return pick(rng, TABLETOP_STAGES[steps]).format(**fill)


def seen_as(facts: Facts, direction_: str) -> str:
    """A direction in the frame, in the words of the scene's domain."""
    if facts.domain != "tabletop":
        return direction_
    return TABLETOP_DIRECTIONS.get(direction_, direction_)


def second_clause(facts: Facts, rng: np.random.Generator) -> str | None:
    """Sometimes a relation between two visible objects, or a hazard near the agent."""
    shown = [i for i, v in enumerate(facts.visible) if v]
    if len(shown) >= 2 and rng.random() < 0.5:
        a, b = rng.choice(shown, size=2, replace=False)
        objs = facts.objects
        return pick(rng, BETWEEN).format(ref=name(objs, objs[a], rng),
                                         other=name(objs, objs[b], rng),
                                         d=seen_as(facts, direction(objs[b].cell, objs[a].cell)))
    if facts.hazards and rng.random() < 0.5:
        return pick(rng, HAZARD).format(agent=facts.agent,
                                        a_hazard=article(pick(rng, facts.hazards)))
    return None


def caption(facts: Facts, rng: np.random.Generator) -> str:
    """What is there, then a clause about the agent and one object (mostly the scene
    group's focus), sometimes a third clause; lower case, clauses joined by ". "."""
    n = len(facts.objects)
    i = facts.focus if rng.random() < 0.7 or n == 1 else int(rng.integers(n))
    clauses = [inventory(facts, rng), relation_to_agent(facts, i, rng)]
    extra = second_clause(facts, rng)
    if extra is not None:
        clauses.append(extra)
    return ". ".join(clauses)
