"""The shapes every game and the corpus draw (see :mod:`arp_lightning.assets`):
registered by name on import. Coordinates are in [-1, 1], y up; each shape returns a boolean
"inside" array. The platformer's sprites (CoinRun's runner, saw and pacing enemy) face right;
mirror a sprite's columns for the left-facing version."""

from __future__ import annotations

import numpy as np

from arp_lightning.assets.sprites import shape


def _disk(x: np.ndarray, y: np.ndarray, cx: float, cy: float, r: float) -> np.ndarray:
    return (x - cx) ** 2 + (y - cy) ** 2 < r**2


def _segment(
    x: np.ndarray, y: np.ndarray, a: tuple[float, float], b: tuple[float, float], width: float
) -> np.ndarray:
    """Points within ``width / 2`` of the segment from ``a`` to ``b``."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0, 1)
    return (x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2 < (width / 2) ** 2


def _polygon(x: np.ndarray, y: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Even-odd rule point-in-polygon test."""
    inside = np.zeros(x.shape, bool)
    for (x0, y0), (x1, y1) in zip(points, np.roll(points, -1, axis=0), strict=True):
        crosses = (y0 > y) != (y1 > y)
        x_at = x0 + (y - y0) * (x1 - x0) / np.where(y1 == y0, 1e-12, y1 - y0)
        inside ^= crosses & (x < x_at)
    return inside


@shape("cheese")
def cheese(x, y):
    """A wedge of cheese with two holes."""
    body = _polygon(x, y, np.array([[-0.9, -0.7], [0.9, -0.7], [0.9, 0.75], [-0.9, 0.1]]))
    holes = _disk(x, y, -0.3, -0.25, 0.2) | _disk(x, y, 0.45, 0.1, 0.16)
    return body & ~holes


@shape("gem")
def gem(x, y):
    """A cut gem: a hexagonal crown over a pointed pavilion."""
    crown = _polygon(x, y, np.array([[-0.85, 0.25], [-0.45, 0.7], [0.45, 0.7], [0.85, 0.25]]))
    pavilion = _polygon(x, y, np.array([[-0.85, 0.25], [0.85, 0.25], [0.0, -0.85]]))
    return crown | pavilion


@shape("diagonal_line")
def diagonal_line(x, y):
    """A thick line from bottom-left to top-right."""
    return _segment(x, y, (-0.75, -0.75), (0.75, 0.75), 0.45)


@shape("straight_line")
def straight_line(x, y):
    """A thick vertical line."""
    return _segment(x, y, (0.0, -0.8), (0.0, 0.8), 0.45)


@shape("star")
def star(x, y):
    """A five-pointed star."""
    angles = np.pi / 2 + np.arange(10) * np.pi / 5
    radii = np.where(np.arange(10) % 2 == 0, 0.95, 0.4)
    return _polygon(x, y, np.stack([radii * np.cos(angles), radii * np.sin(angles) - 0.08], 1))


@shape("key")
def key(x, y):
    """A key: a ring bow, a shaft and two teeth."""
    ring = _disk(x, y, -0.5, 0.0, 0.42) & ~_disk(x, y, -0.5, 0.0, 0.2)
    shaft = (x > -0.12) & (x < 0.9) & (np.abs(y) < 0.13)
    teeth = ((np.abs(x - 0.55) < 0.09) | (np.abs(x - 0.8) < 0.09)) & (y < 0) & (y > -0.42)
    return ring | shaft | teeth


@shape("coin")
def coin(x, y):
    """A coin: a disk with an engraved ring."""
    return _disk(x, y, 0, 0, 0.85) & ~(_disk(x, y, 0, 0, 0.62) & ~_disk(x, y, 0, 0, 0.5))


@shape("square")
def square(x, y):
    """A filled square (solid tiles, crates)."""
    return (np.abs(x) < 0.9) & (np.abs(y) < 0.9)


@shape("mouse")
def mouse(x, y):
    """The maze agent seen from above: body, head and two round ears."""
    body = ((x / 0.55) ** 2 + ((y + 0.2) / 0.7) ** 2) < 1
    head = _disk(x, y, 0, 0.42, 0.32)
    ears = _disk(x, y, -0.42, 0.62, 0.24) | _disk(x, y, 0.42, 0.62, 0.24)
    tail = _segment(x, y, (0.0, -0.85), (0.35, -0.98), 0.1)
    return body | head | ears | tail


@shape("mouse_ears")
def mouse_ears(x, y):
    return _disk(x, y, -0.42, 0.62, 0.13) | _disk(x, y, 0.42, 0.62, 0.13)


@shape("mouse_eyes")
def mouse_eyes(x, y):
    return _disk(x, y, -0.13, 0.48, 0.08) | _disk(x, y, 0.13, 0.48, 0.08)


MOUSE_LAYERS = (("mouse", "grey"), ("mouse_ears", "pink"), ("mouse_eyes", "black"))


@shape("saw")
def saw(x, y):
    """A circular saw blade: sixteen teeth around a hub with a hole."""
    angles = np.arange(32) * np.pi / 16
    radii = np.where(np.arange(32) % 2 == 0, 0.95, 0.72)
    blade = _polygon(x, y, np.stack([radii * np.cos(angles), radii * np.sin(angles)], 1))
    return blade & ~_disk(x, y, 0, 0, 0.18)


@shape("saw_hub")
def saw_hub(x, y):
    return _disk(x, y, 0, 0, 0.42) & ~_disk(x, y, 0, 0, 0.18)


@shape("runner")
def runner(x, y):
    """The platformer agent, three quarters of a tile wide: head, torso and two legs."""
    head = _disk(x, y, 0.05, 0.5, 0.36)
    torso = ((x / 0.55) ** 2 + ((y + 0.1) / 0.42) ** 2) < 1
    legs = (_segment(x, y, (-0.25, -0.35), (-0.3, -0.92), 0.24)
            | _segment(x, y, (0.25, -0.35), (0.3, -0.92), 0.24))
    return head | torso | legs


@shape("runner_eye")
def runner_eye(x, y):
    return _disk(x, y, 0.22, 0.55, 0.14)


@shape("runner_pupil")
def runner_pupil(x, y):
    return _disk(x, y, 0.28, 0.55, 0.07)


RUNNER_LAYERS = (("runner", "green"), ("runner_eye", "white"), ("runner_pupil", "black"))


@shape("enemy")
def enemy(x, y):
    """A pacing slime: a dome with a flat, wavy base."""
    dome = ((x / 0.92) ** 2 + ((y + 0.55) / 1.2) ** 2 < 1) & (y > -0.85)
    return dome & ~((y < -0.7) & (np.cos(x * 9) > 0.6))


@shape("enemy_eyes")
def enemy_eyes(x, y):
    return _disk(x, y, 0.0, 0.05, 0.2) | _disk(x, y, 0.45, 0.05, 0.2)


@shape("enemy_pupils")
def enemy_pupils(x, y):
    return _disk(x, y, 0.08, 0.02, 0.09) | _disk(x, y, 0.53, 0.02, 0.09)


ENEMY_LAYERS = (("enemy", "purple"), ("enemy_eyes", "white"), ("enemy_pupils", "black"))
SAW_LAYERS = (("saw", "grey"), ("saw_hub", "white"))
