"""Frames and units, written once and used everywhere.

Global frame
    The map frame of the scenario source (procedural towns: x east, y north; nuScenes: its
    global map frame). Meters, radians, counter-clockwise yaw from +x.

Ego frame (every Sample quantity)
    Origin at the ego box centre at the current key frame t0, **x forward, y left**, meters;
    yaw in radians, counter-clockwise, 0 = straight ahead, wrapped to (-pi, pi].

BEV range
    x in [-30, 30] m (60 m longitudinal), y in [-15, 15] m (30 m lateral), as the paper.

Raster convention (``raster[c, i, j]``)
    Row ``i`` runs from the front edge backwards, column ``j`` from the left edge rightwards:
    cell centre ``x = x_max - (i + 0.5) * res``, ``y = y_max - (j + 0.5) * res``. Shown as an
    image, the ego faces up.

Time
    Simulation / source step dt = 0.1 s (10 Hz). Key frames every 0.5 s (2 Hz). A sample has 4
    history key frames (t0 - 1.5 s .. t0) and 6 future key frames (t0 + 0.5 s .. t0 + 3 s).
"""

from __future__ import annotations

import numpy as np

SIM_DT = 0.1
KEYFRAME_DT = 0.5
STEPS_PER_KEYFRAME = 5
HISTORY_FRAMES = 4
FUTURE_FRAMES = 6

# BEV range (m) of the ego frame and the raster cell size (m); see the module docstring.
BEV_X_RANGE = (-30.0, 30.0)
BEV_Y_RANGE = (-15.0, 15.0)
RASTER_RES = 0.5


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles (radians) to (-pi, pi]."""
    a = np.asarray(a, dtype=np.float64)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def rotation(yaw: float) -> np.ndarray:
    """2x2 rotation matrix R(yaw): a vector in the rotated frame -> the parent frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def to_ego(xy: np.ndarray, origin: np.ndarray, yaw: float) -> np.ndarray:
    """Global points (..., 2) -> ego frame of a pose (origin (2,), yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(xy, dtype=np.float64) - origin
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def from_ego(xy: np.ndarray, origin: np.ndarray, yaw: float) -> np.ndarray:
    """Ego-frame points (..., 2) -> global frame; the inverse of :func:`to_ego`."""
    c, s = np.cos(yaw), np.sin(yaw)
    p = np.asarray(xy, dtype=np.float64)
    return np.stack([c * p[..., 0] - s * p[..., 1], s * p[..., 0] + c * p[..., 1]], axis=-1) + origin


def yaw_to_ego(yaw: np.ndarray, ego_yaw: float) -> np.ndarray:
    """Global yaw -> ego-frame yaw, wrapped."""
    return wrap_angle(np.asarray(yaw) - ego_yaw)
