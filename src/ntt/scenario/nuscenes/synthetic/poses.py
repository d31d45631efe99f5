"""Time and ego pose of a synthetic scene: key frame times, fractional scenario steps, the rear
axle (:data:`ntt.camera_rig.REAR_AXLE_TO_CENTRE` behind the box centre), the CAN bus signals and
rotation quaternions ([w, x, y, z], the devkit's order)."""

from __future__ import annotations

import numpy as np

from ntt.camera_rig import REAR_AXLE_TO_CENTRE
from ntt.frames import KEYFRAME_DT, STEPS_PER_KEYFRAME
from ntt.scenario.schema import EgoTrack, Scenario

KEYFRAME_JITTER_S = 0.01  # key frame times: 0.5 s apart up to U(-jitter, jitter)


# ---------------------------------------------------------------------------------------------- time


def scene_steps(utimes: np.ndarray, keyframe_utimes: np.ndarray) -> np.ndarray:
    """(M,) fractional scenario steps of the times ``utimes`` (M,) (microseconds) of a scene whose
    key frames are at ``keyframe_utimes`` (K,), K >= 2: piecewise linear, step 5k at key frame k,
    extended linearly beyond the first and last key frames."""
    t = np.asarray(keyframe_utimes, dtype=np.float64)
    u = np.asarray(utimes, dtype=np.float64)
    k = np.clip(np.searchsorted(t, u, side="right") - 1, 0, len(t) - 2)
    return STEPS_PER_KEYFRAME * (k + (u - t[k]) / (t[k + 1] - t[k]))


def draw_keyframe_utimes(rng: np.random.Generator, scenario: Scenario, t0: int) -> np.ndarray:
    """(K,) int64 microseconds: t_k = t0 + 0.5 k + U(-jitter, jitter) s."""
    k = np.arange((scenario.num_steps - 1) // STEPS_PER_KEYFRAME + 1)
    jitter = rng.uniform(-KEYFRAME_JITTER_S, KEYFRAME_JITTER_S, len(k))
    return t0 + np.round((k * KEYFRAME_DT + jitter) * 1e6).astype(np.int64)


def between(t0: int, t1: int, periods: int) -> list[int]:
    """The periods - 1 times (microseconds) that split [t0, t1] into ``periods`` even parts."""
    return [int(t0 + round(m * (t1 - t0) / periods)) for m in range(1, periods)]


def at_steps(values: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """values (T, ...) per scenario step, linearly interpolated at fractional ``steps`` (M,) and
    extrapolated beyond 0 .. T-1 by the end segments; exact at integer steps."""
    i = np.clip(np.floor(steps).astype(np.int64), 0, len(values) - 2)
    w = (steps - i).reshape(-1, *([1] * (values.ndim - 1)))
    return (1.0 - w) * values[i] + w * values[i + 1]


# ---------------------------------------------------------------------------------------------- ego


def rear_axle(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(..., 2) rear-axle positions of box centres ``xy`` (..., 2) heading ``yaw`` (...,)."""
    return xy - REAR_AXLE_TO_CENTRE * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


def ego_at(ego: EgoTrack, steps: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The global rear axle (M, 2) and heading (M,) of the ego at fractional ``steps`` (M,)."""
    xy = at_steps(ego.xy, steps)
    yaw = at_steps(np.unwrap(ego.yaw), steps)
    return rear_axle(xy, yaw) + offset, yaw


def can_signals(ego: EgoTrack, dt: float) -> np.ndarray:
    """(T, 5) per step, the vehicle frame's (x forward, y left) motion that the CAN bus reports:
    forward speed (m/s, the velocity along the heading), lateral speed of the rear axle (m/s),
    forward acceleration (m/s^2, the speed's derivative), lateral acceleration (m/s^2, speed x
    yaw rate), yaw rate (rad/s, the unwrapped heading's derivative). Derivatives: second-order
    central differences, one-sided at the ends (``np.gradient``)."""
    heading = np.stack([np.cos(ego.yaw), np.sin(ego.yaw)], axis=-1)
    left = np.stack([-heading[:, 1], heading[:, 0]], axis=-1)
    speed = (ego.vel * heading).sum(-1)
    yaw_rate = np.gradient(np.unwrap(ego.yaw), dt)
    lateral = (ego.vel * left).sum(-1) - yaw_rate * REAR_AXLE_TO_CENTRE
    return np.stack([speed, lateral, np.gradient(speed, dt), speed * yaw_rate, yaw_rate], axis=-1)


# ---------------------------------------------------------------------------------------------- rotations


def yaw_quaternion(yaw: float) -> list[float]:
    """[w, x, y, z] of a rotation by ``yaw`` (rad) about +z."""
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def matrix_quaternion(r: np.ndarray) -> list[float]:
    """[w, x, y, z] (w >= 0) of a rotation matrix (3, 3), from its largest component (Shepperd)."""
    if np.trace(r) > 0:
        s = 2.0 * np.sqrt(1.0 + np.trace(r))  # 4 w
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])  # 4 x
        q = [(r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])  # 4 y
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])  # 4 z
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4]
    sign = 1.0 if q[0] >= 0 else -1.0
    return [float(sign * v) for v in q]
