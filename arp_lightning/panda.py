"""The Franka Panda of ``pybullet_data``, shared by the Pick Up Cup env and the tabletop corpus.

The env (``plugins/envs/pickup_cup``) drives it with physics; the pretraining corpus
(:mod:`arp_lightning.corpus.tabletop`) only poses it for a picture. Both load it the same
way and solve the same inverse kinematics, the gripper pointing down.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data

PANDA_URDF = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
ARM_JOINTS = tuple(range(7))
FINGER_JOINTS = (9, 10)
HAND_LINK = 8
GRASP_LINK = 11  # panda_grasptarget, between the fingertips
HOME = (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785)  # the gripper above the table, pointing down
FINGER_OPEN = 0.04  # metres per finger
FINGER_FRICTION = 1.0
IK_ITERATIONS = 100  # stops early at the default residual threshold
POINTING_DOWN = pybullet.getQuaternionFromEuler((np.pi, 0.0, 0.0))


def load_panda(client: int, meshes: str) -> int:
    """The Panda on a fixed base at the origin; ``meshes="simple"`` draws its collision
    meshes (about 3,000 triangles instead of 100,000: the renderer's cost), light grey with
    a dark hand."""
    text = PANDA_URDF.read_text()
    if meshes == "simple":
        text = text.replace("package://meshes/visual/", "package://meshes/collision/")
    text = text.replace("package://meshes/", f"{PANDA_URDF.parent / 'meshes'}/")
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "panda.urdf")
        Path(path).write_text(text)
        body = pybullet.loadURDF(path, useFixedBase=True, physicsClientId=client)
    if meshes == "simple":
        for link in range(-1, pybullet.getNumJoints(body, physicsClientId=client)):
            grey = 0.35 if link in (HAND_LINK, *FINGER_JOINTS) else 0.92
            pybullet.changeVisualShape(body, link, rgbaColor=(grey, grey, grey, 1.0),
                                       physicsClientId=client)
    for finger in FINGER_JOINTS:
        pybullet.changeDynamics(body, finger, lateralFriction=FINGER_FRICTION,
                                physicsClientId=client)
    return body


def joint_limits(client: int, body: int) -> dict[str, list[float]]:
    """The arm joints' limits and ranges as :func:`solve_ik` takes them."""
    info = [pybullet.getJointInfo(body, j, physicsClientId=client) for j in ARM_JOINTS]
    low, high = [i[8] for i in info], [i[9] for i in info]
    return {"lowerLimits": low, "upperLimits": high,
            "jointRanges": [h - lo for h, lo in zip(high, low, strict=True)]}


def solve_ik(client: int, body: int, position, limits: dict[str, list[float]]) -> np.ndarray:
    """Arm joint angles [7] that put the point between the fingertips at ``position``, the
    gripper pointing down, near :data:`HOME` (seeded with the current joint state)."""
    q = pybullet.calculateInverseKinematics(
        body, GRASP_LINK, list(position), POINTING_DOWN, restPoses=list(HOME),
        maxNumIterations=IK_ITERATIONS, physicsClientId=client, **limits,
    )
    return np.array(q[: len(ARM_JOINTS)])
