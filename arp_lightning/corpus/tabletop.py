"""Tabletop corpus scenes: a Panda gripper over a table with cups and other objects (pybullet).

The third visual domain, for the manipulation task of section 4.2: a table seen from above
at an angle, cups, blocks and balls of every colour, a robot arm, and what holding and
lifting look like. Layouts come from this module's own generator (objects anywhere on the
table, a camera anywhere around it, random table and wall colours, sometimes a line across
the table), never from the task's levels or demonstrations. A scene group shows one layout
with the gripper at the graded :data:`STAGES` of picking up the focus object: away from it
(often over another object, the hardest negative), right above it, holding it on the table,
lifting it. An object's ``steps`` in :class:`~arp_lightning.corpus.scene.Facts` counts
the stages still to go (1 when it is lifted), so the corpus's progress probe reads it as it
reads path distances in the other domains; ``cell`` is where the object is in the frame
(pixel row, column), so directions and reading order are those of the picture.

Each process keeps one pybullet world (DIRECT mode, software renderer) and poses it per
frame: the arm by inverse kinematics (no physics), the objects by resetting their poses.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import pybullet

from arp_lightning import assets
from arp_lightning.corpus.scene import (
    IGNORE,
    Facts,
    Regions,
    SceneObject,
    direction,
    object_text,
)
from arp_lightning.panda import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FINGER_OPEN,
    GRASP_LINK,
    HOME,
    joint_limits,
    load_panda,
    solve_ik,
)

SHAPES = {"cup": 0.6, "block": 0.2, "ball": 0.2}
HALF_WIDTH = {"cup": 0.03, "block": 0.025, "ball": 0.03}  # metres: what the fingers close on
HEIGHT = {"cup": 0.08, "block": 0.05, "ball": 0.06}
COLOURS = ("red", "blue", "green", "yellow", "orange", "purple", "pink", "cyan", "white",
           "grey", "brown", "black")
MAX_OBJECTS = 3
STAGES = ("away", "above", "holding", "lifted")
OBJECT_AREA = ((0.30, 0.78), (-0.30, 0.30))  # x (away from the robot), y: within reach
MIN_OBJECT_DISTANCE = 0.12
TABLE_X, TABLE_HALF_WIDTH, TABLE_THICKNESS = (-0.20, 0.90), 0.55, 0.04
PARKED = (0.0, 3.0, -2.0)  # unused objects wait out of sight
IK_ROUNDS = 3  # reset-and-solve rounds: each solution seeds the next
STUFF = {"floor": "a floor", "wall": "a wall", "table": "a table"}  # region names of the scenery
ROBOT = "a robot arm"


@dataclass(frozen=True)
class Camera:
    target: tuple[float, float, float]
    distance: float
    yaw: float
    pitch: float
    fov: float


@dataclass(frozen=True)
class Layout:
    """A table, its objects (``cell`` filled in by :func:`draw`'s projection) and the camera."""

    objects: tuple[SceneObject, ...]
    places: tuple[tuple[float, float], ...]  # each object's (x, y) on the table
    camera: Camera
    table_rgb: tuple[float, float, float]
    wall_rgb: tuple[float, float, float]
    line: tuple[float, str] | None  # (x, colour) of a line across the table, or none


@dataclass(frozen=True)
class Gripper:
    """Where the point between the fingertips is, how far the fingers are open, and which
    object (if any) rides along, lifted with the gripper."""

    stage: str
    position: tuple[float, float, float]
    finger: float  # metres per finger
    carried: int | None


def _rgb(name: str) -> tuple[float, float, float]:
    return tuple(v / 255 for v in assets.COLOURS[name])


def sample_layout(rng: np.random.Generator) -> Layout:
    """1-3 objects of distinct kinds at least :data:`MIN_OBJECT_DISTANCE` apart, a random
    camera around the table (yaw 45-135 degrees, pitch 30-70 down, 0.8-1.3 m away)."""
    count = int(rng.integers(1, MAX_OBJECTS + 1))
    kinds: list[tuple[str, str]] = []
    while len(kinds) < count:
        shape = str(rng.choice(list(SHAPES), p=list(SHAPES.values())))
        kind = (shape, str(rng.choice(COLOURS)))
        if kind not in kinds:
            kinds.append(kind)
    places: list[tuple[float, float]] = []
    while len(places) < count:
        xy = (float(rng.uniform(*OBJECT_AREA[0])), float(rng.uniform(*OBJECT_AREA[1])))
        if all(np.hypot(xy[0] - p[0], xy[1] - p[1]) >= MIN_OBJECT_DISTANCE for p in places):
            places.append(xy)
    camera = Camera((float(rng.uniform(0.35, 0.55)), float(rng.uniform(-0.1, 0.1)),
                     float(rng.uniform(0.0, 0.2))), float(rng.uniform(0.8, 1.3)),
                    float(rng.uniform(45, 135)), float(rng.uniform(-70, -30)), 50.0)
    wood = rng.uniform(0.3, 0.75)
    table = (wood, wood * rng.uniform(0.6, 0.85), wood * rng.uniform(0.35, 0.6))
    wall = tuple(float(v) for v in rng.uniform(0.4, 0.85, 3))
    line = ((float(rng.uniform(0.35, 0.75)), str(rng.choice(COLOURS)))
            if rng.random() < 0.3 else None)
    objects = tuple(SceneObject(s, c, (0, 0)) for s, c in kinds)
    return Layout(objects, tuple(places), camera, tuple(float(v) for v in table), wall, line)


def graded_positions(layout: Layout, focus: int, count: int,
                     rng: np.random.Generator) -> list[Gripper]:
    """``count`` grippers, the :data:`STAGES` in turn, of picking up object ``focus``."""
    return [_gripper(layout, focus, STAGES[k % len(STAGES)], rng) for k in range(count)]


def _gripper(layout: Layout, focus: int, stage: str, rng: np.random.Generator) -> Gripper:
    x, y = layout.places[focus]
    shape = layout.objects[focus].shape
    grip = HALF_WIDTH[shape] - 0.002  # the fingers press on the object's sides
    if stage == "lifted":
        z = HEIGHT[shape] / 2 + float(rng.uniform(0.08, 0.25))
        return Gripper(stage, (x, y, z), grip, focus)
    if stage == "holding":
        return Gripper(stage, (x, y, HEIGHT[shape] / 2), grip, None)
    if stage == "above":
        dx, dy = rng.uniform(-0.015, 0.015, 2)
        return Gripper(stage, (x + dx, y + dy, HEIGHT[shape] + float(rng.uniform(0.04, 0.12))),
                       FINGER_OPEN, None)
    others = [i for i in range(len(layout.objects)) if i != focus]
    if others and rng.random() < 0.5:  # over another object: the same picture, another goal
        ox, oy = layout.places[others[int(rng.integers(len(others)))]]
        return Gripper(stage, (ox, oy, float(rng.uniform(0.12, 0.25))), FINGER_OPEN, None)
    while True:
        px, py = float(rng.uniform(0.3, 0.75)), float(rng.uniform(-0.35, 0.35))
        if np.hypot(px - x, py - y) >= 0.2:
            return Gripper(stage, (px, py, float(rng.uniform(0.1, 0.4))), FINGER_OPEN, None)


def pose(rng: np.random.Generator) -> dict:
    """Everything about the gripper is in its :class:`Gripper`."""
    return {}


def object_steps(layout: Layout, gripper: Gripper) -> tuple[int, ...]:
    """Stages still to go for each object: 1 lifted, 2 held, 3 the gripper above it, 4 else."""
    steps = []
    for i, xy in enumerate(layout.places):
        if gripper.carried == i:
            steps.append(1)
        elif gripper.stage == "holding" and np.allclose(gripper.position[:2], xy):
            steps.append(2)
        elif (np.hypot(gripper.position[0] - xy[0], gripper.position[1] - xy[1]) < 0.03
              and gripper.position[2] < 0.3):
            steps.append(3)
        else:
            steps.append(4)
    return tuple(steps)


def facts(layout: Layout, gripper: Gripper, focus: int) -> Facts:
    world = _world()
    cells = [world.pixel(p, layout.camera) for p in world.object_centres(layout, gripper)]
    objects = tuple(SceneObject(o.shape, o.colour, cell)
                    for o, cell in zip(layout.objects, cells, strict=True))
    hand = world.pixel(gripper.position, layout.camera)
    return Facts("tabletop", "gripper", objects, object_steps(layout, gripper),
                 tuple(direction(hand, o.cell) for o in objects),
                 tuple(world.in_frame(c) for c in cells), (), focus)


def agent_pixel(layout: Layout, gripper: Gripper, frame_size: int) -> tuple[int, int] | None:
    """Where the point between the fingertips projects to (None outside the frame)."""
    cell = _world().pixel(gripper.position, layout.camera, frame_size)
    return cell if World.in_frame(cell, frame_size) else None


def draw(layout: Layout, gripper: Gripper, frame_size: int) -> np.ndarray:
    """The scene as a uint8 [frame_size, frame_size, 3] frame from the layout's camera."""
    return _world().picture(layout, gripper, frame_size)[0]


def region_texts() -> set[str]:
    """Every name :func:`regions` can give a pixel."""
    objects = {object_text(SceneObject(s, c, (0, 0))) for s in SHAPES for c in COLOURS}
    return objects | {f"a {c} line" for c in COLOURS} | set(STUFF.values()) | {ROBOT}


def regions(layout: Layout, gripper: Gripper, frame_size: int) -> Regions:
    """What each pixel of :func:`draw`'s frame shows (pybullet's segmentation of the same
    render): the objects and the robot arm, the table, a line on it, the wall and floor."""
    _, segmentation, names = _world().picture(layout, gripper, frame_size)
    ids = np.full(segmentation.shape, IGNORE, np.uint8)
    texts = sorted(set(names.values()))
    for body, name in names.items():
        ids[segmentation == body] = texts.index(name)
    things = tuple(t not in STUFF.values() for t in texts)
    return Regions(ids, tuple(texts), things)


class World:
    """One pybullet world: floor, wall, table, a line, the Panda and a pool of objects."""

    def __init__(self) -> None:
        self.client = c = pybullet.connect(pybullet.DIRECT)
        self.floor = self._body(pybullet.GEOM_BOX, (0.35, 0.0, -0.75), halfExtents=(3, 3, 0.01))
        self.wall = self._body(pybullet.GEOM_BOX, (-1.0, 0.0, 1.0), halfExtents=(0.01, 3, 2))
        x0, x1 = TABLE_X
        self.table = self._body(pybullet.GEOM_BOX, ((x0 + x1) / 2, 0.0, -TABLE_THICKNESS / 2),
                                halfExtents=((x1 - x0) / 2, TABLE_HALF_WIDTH, TABLE_THICKNESS / 2))
        self.line = self._body(pybullet.GEOM_BOX, PARKED, halfExtents=(0.0075, 0.35, 0.0005))
        self.arm = load_panda(c, "simple")
        self.limits = joint_limits(c, self.arm)
        geoms = {"cup": (pybullet.GEOM_CYLINDER, {"radius": HALF_WIDTH["cup"],
                                                  "length": HEIGHT["cup"]}),
                 "block": (pybullet.GEOM_BOX, {"halfExtents": (HALF_WIDTH["block"],) * 2
                                               + (HEIGHT["block"] / 2,)}),
                 "ball": (pybullet.GEOM_SPHERE, {"radius": HEIGHT["ball"] / 2})}
        self.pool = {s: [self._body(g, PARKED, **kw) for _ in range(MAX_OBJECTS)]
                     for s, (g, kw) in geoms.items()}
        self._last = None

    def _body(self, geom: int, position, **shape) -> int:
        visual = pybullet.createVisualShape(geom, physicsClientId=self.client, **shape)
        return pybullet.createMultiBody(0, -1, visual, position, physicsClientId=self.client)

    def _colour(self, body: int, rgb) -> None:
        pybullet.changeVisualShape(body, -1, rgbaColor=(*rgb, 1.0), physicsClientId=self.client)

    def _place(self, body: int, position) -> None:
        pybullet.resetBasePositionAndOrientation(body, position, (0, 0, 0, 1),
                                                 physicsClientId=self.client)

    def object_centres(self, layout: Layout, gripper: Gripper) -> list[tuple[float, float, float]]:
        """Each object's centre: on the table, or hanging between the fingers if carried."""
        return [gripper.position if gripper.carried == i else (x, y, HEIGHT[o.shape] / 2)
                for i, (o, (x, y)) in enumerate(zip(layout.objects, layout.places, strict=True))]

    def pose(self, layout: Layout, gripper: Gripper) -> dict[int, str]:
        """Pose the world for one scene; the region name of each body in view."""
        names = {self.floor: STUFF["floor"], self.wall: STUFF["wall"],
                 self.table: STUFF["table"], self.arm: ROBOT}
        self._colour(self.table, layout.table_rgb)
        self._colour(self.wall, layout.wall_rgb)
        self._colour(self.floor, tuple(0.5 * v for v in layout.wall_rgb))
        if layout.line is None:
            self._place(self.line, PARKED)
        else:
            self._place(self.line, (layout.line[0], 0.0, 0.0005))
            self._colour(self.line, _rgb(layout.line[1]))
            names[self.line] = f"a {layout.line[1]} line"
        free = {s: list(bodies) for s, bodies in self.pool.items()}
        for o, centre in zip(layout.objects, self.object_centres(layout, gripper), strict=True):
            body = free[o.shape].pop()
            self._place(body, centre)
            self._colour(body, _rgb(o.colour))
            names[body] = object_text(o)
        for bodies in free.values():
            for body in bodies:
                self._place(body, PARKED)
        for joint, q in zip(ARM_JOINTS, HOME, strict=True):
            pybullet.resetJointState(self.arm, joint, q, physicsClientId=self.client)
        for _ in range(IK_ROUNDS):
            q = solve_ik(self.client, self.arm, gripper.position, self.limits)
            for joint, angle in zip(ARM_JOINTS, q, strict=True):
                pybullet.resetJointState(self.arm, joint, angle, physicsClientId=self.client)
        for finger in FINGER_JOINTS:
            pybullet.resetJointState(self.arm, finger, gripper.finger, physicsClientId=self.client)
        return names

    def picture(self, layout: Layout, gripper: Gripper, frame_size: int
                ) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
        """(frame uint8 [S, S, 3], pybullet's segmentation int [S, S], region name of each
        body) of one scene; the last one is kept, so :func:`draw` and :func:`regions` of a
        scene render it once."""
        key = (layout, gripper, frame_size)
        if self._last is None or self._last[0] != key:
            names = self.pose(layout, gripper)
            self._last = (key, *self.render(layout.camera, frame_size), names)
        return self._last[1:]

    def grasp_point(self) -> np.ndarray:
        """Where the point between the fingertips is after :meth:`pose` (for tests)."""
        return np.array(pybullet.getLinkState(self.arm, GRASP_LINK, computeForwardKinematics=True,
                                              physicsClientId=self.client)[4])

    @staticmethod
    def matrices(camera: Camera) -> tuple[list[float], list[float]]:
        view = pybullet.computeViewMatrixFromYawPitchRoll(camera.target, camera.distance,
                                                          camera.yaw, camera.pitch, 0.0, 2)
        return view, pybullet.computeProjectionMatrixFOV(camera.fov, 1.0, 0.05, 5.0)

    def pixel(self, point, camera: Camera, frame_size: int = 64) -> tuple[int, int]:
        """The (row, column) a world point projects to (rows from the top)."""
        view, projection = (np.array(m).reshape(4, 4).T for m in self.matrices(camera))
        clip = projection @ view @ np.array([*point, 1.0])
        x, y = clip[:2] / clip[3]
        return int((1 - y) / 2 * frame_size), int((x + 1) / 2 * frame_size)

    @staticmethod
    def in_frame(cell: tuple[int, int], frame_size: int = 64) -> bool:
        return 0 <= cell[0] < frame_size and 0 <= cell[1] < frame_size

    def render(self, camera: Camera, frame_size: int) -> tuple[np.ndarray, np.ndarray]:
        """The frame uint8 [S, S, 3] and the body seen at each pixel int [S, S] (-1: none)."""
        view, projection = self.matrices(camera)
        _, _, rgba, _, segmentation = pybullet.getCameraImage(
            frame_size, frame_size, view, projection, shadow=0,
            renderer=pybullet.ER_TINY_RENDERER, physicsClientId=self.client)
        frame = np.asarray(rgba, np.uint8).reshape(frame_size, frame_size, 4)[:, :, :3].copy()
        return frame, np.asarray(segmentation, np.int64).reshape(frame_size, frame_size)


_WORLDS: dict[int, World] = {}


def _world() -> World:
    """This process's world (a DataLoader worker builds its own)."""
    pid = os.getpid()
    if pid not in _WORLDS:
        _WORLDS[pid] = World()
    return _WORLDS[pid]
