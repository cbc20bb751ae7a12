"""The scene's fixed dimensions (metres, z up, the arm's base at the origin on the table top).

Cups stand in the cup area, a rectangle of the table in front of the arm: depth (x) from
``CUP_AREA_NEAR`` (the robot's side) to ``CUP_AREA_NEAR + TABLE_DEPTH`` (the camera's
side), width (y) ``[-CUP_AREA_HALF_WIDTH, CUP_AREA_HALF_WIDTH]``. Variant regions are
fractions of that depth (appendix D: 80% of the table for training, 20% for testing).
"""

CUP_AREA_NEAR = 0.28
TABLE_DEPTH = 0.50
CUP_AREA_HALF_WIDTH = 0.25
CUP_RADIUS = 0.03
CUP_HEIGHT = 0.08
CUP_MASS = 0.1
MIN_CUP_DISTANCE = 0.14  # centre to centre: the open gripper around one cup misses the other
# The table top's box (a margin around the cup area, under the arm's base too).
TABLE_X = (-0.20, 0.86)
TABLE_HALF_WIDTH = 0.50
TABLE_THICKNESS = 0.04
