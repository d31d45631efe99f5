"""The ego's drive and what lies near it: where the traffic generator puts most of the agents,
so that the ego meets them (global frame, meters).

The *drive* is the ego's path from ``near_ego_behind`` behind its start to where it would be
after ``duration_s`` at its desired speed (``EgoPlan.drive``), sampled every ``DRIVE_SPACING``
m. A place is *near* the drive when it lies within ``near_ego_radius`` of a drive sample (the
distance to the path itself may be up to ``DRIVE_SPACING / 2`` less). The radius covers the
BEV range's half width (15 m) plus the arms of the junctions the ego passes.

The ego's own lanes are the exception: a vehicle may start on them only at a *safe gap* to the
ego (:func:`safe_gap`), so that the ego never starts in a collision it cannot brake out of.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ntt.geometry import arc_length, interpolate_at
from ntt.scenario.procedural.expert import EgoPlan
from ntt.scenario.procedural.style import TrafficConfig

DRIVE_SPACING = 5.0  # m


@dataclass
class Drive:
    """points (D, 2) the drive samples; radius (m); ``near(xy)`` tests points against them."""

    points: np.ndarray
    radius: float
    _tree: cKDTree

    def near(self, xy: np.ndarray) -> np.ndarray:
        """(N,) bool: is each of ``xy`` (N, 2) within ``radius`` of a drive sample?"""
        if len(xy) == 0:
            return np.zeros(0, bool)
        d, _ = self._tree.query(xy, distance_upper_bound=self.radius)
        return np.isfinite(d)


def ego_drive(ego: EgoPlan, cfg: TrafficConfig) -> Drive:
    """The drive of ``ego`` (see the module docstring)."""
    if cfg.near_ego_radius <= 0:
        raise ValueError(f"near_ego_radius must be > 0, got {cfg.near_ego_radius}")
    length = arc_length(ego.polyline)[-1]
    a = max(ego.s0 - cfg.near_ego_behind, 0.0)
    b = min(ego.s0 + ego.drive, length)
    points = interpolate_at(ego.polyline, np.linspace(a, b, int(np.ceil((b - a) / DRIVE_SPACING)) + 1))
    return Drive(points, cfg.near_ego_radius, cKDTree(points))


def start_xy(ego: EgoPlan) -> np.ndarray:
    """(2,) the ego's start position."""
    return interpolate_at(ego.polyline, [ego.s0])[0]


def near_weights(points: np.ndarray, origin: np.ndarray, scale: float) -> np.ndarray:
    """(N,) town-wide spawn probabilities of ``points`` (N, 2), proportional to
    exp(-|point - origin| / scale)."""
    w = np.exp(-np.linalg.norm(points - origin, axis=1) / scale)
    return w / w.sum()


def safe_gap(ahead: bool, v_ego: float, v: float, cfg: TrafficConfig) -> float:
    """Smallest bumper gap (m) between the ego (speed ``v_ego``) and a vehicle (speed ``v``)
    starting in the same lane, ``ahead`` of the ego or behind it: the follower keeps
    ``min_gap`` plus its time headway plus the difference of the braking distances at the
    comfortable deceleration (zero when the follower is the slower one)."""
    v_f, v_l = (v_ego, v) if ahead else (v, v_ego)
    return cfg.min_gap + v_f * cfg.headway + max(v_f * v_f - v_l * v_l, 0.0) / (2 * cfg.comfort_decel)
