"""How busy a scenario is around the ego: what its samples see (any :class:`Scenario`).

At each key frame (a sample's t0: every 5th step from 15 to T - 31, as the sample builder
at its default stride)
- ``in_range``: valid agents whose centre lies in the BEV range of the ego frame
  (:data:`ntt.frames.BEV_X_RANGE` x :data:`ntt.frames.BEV_Y_RANGE`);
- ``lead``: a vehicle in the ego's lane ahead: centre within ``lane_half_width`` of the ego's
  route path, 0 < arc length ahead (centre to centre) <= ``lead_range``, heading within
  ``lead_max_angle`` of the path's (so that cross traffic in a junction does not count).

Whole drive: ``travel`` (m) the ego's path length, ``stopped`` the share of steps with the ego
slower than ``stopped_speed``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE, FUTURE_FRAMES, HISTORY_FRAMES, STEPS_PER_KEYFRAME, to_ego
from ntt.geometry import arc_length
from ntt.scenario.schema import Scenario
from ntt.vocabulary import VEHICLE


@dataclass(frozen=True)
class DensityConfig:
    lane_half_width: float = 1.6  # lateral reach of "in the ego's lane" (m)
    lead_range: float = 30.0  # a lead vehicle is at most this far ahead along the path (m)
    lead_max_angle: float = np.pi / 4  # heading difference to the path (rad)
    stopped_speed: float = 0.2  # the ego counts as stopped below this (m/s)


@dataclass
class Density:
    """Per key frame (K,): ``in_range`` int, ``lead`` bool; per drive: travel (m), stopped (share)."""

    steps: np.ndarray
    in_range: np.ndarray
    lead: np.ndarray
    travel: float
    stopped: float


def key_steps(num_steps: int) -> np.ndarray:
    """(K,) sample t0 steps: 1.5 s of history before and 3 s of future after each."""
    first = (HISTORY_FRAMES - 1) * STEPS_PER_KEYFRAME
    return np.arange(first, num_steps - FUTURE_FRAMES * STEPS_PER_KEYFRAME, STEPS_PER_KEYFRAME)


def _project(points: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (N,), arc length (N,) and segment heading (N,) of the nearest point of ``poly``
    (S + 1, 2) to each of ``points`` (N, 2)."""
    a, ab = poly[:-1], np.diff(poly, axis=0)
    ab2 = np.maximum((ab**2).sum(1), 1e-12)
    d = points[:, None] - a[None]  # (N, S, 2)
    t = np.clip((d * ab).sum(-1) / ab2, 0.0, 1.0)
    dist = np.linalg.norm(d - t[..., None] * ab, axis=-1)
    k = dist.argmin(1)
    n = np.arange(len(points))
    s = arc_length(poly)[k] + t[n, k] * np.sqrt(ab2[k])
    return dist[n, k], s, np.arctan2(ab[k, 1], ab[k, 0])


def scenario_density(scn: Scenario, cfg: DensityConfig | None = None) -> Density:
    """The density measures of ``scn`` (see the module docstring)."""
    cfg = cfg or DensityConfig()
    e, a, route = scn.ego, scn.agents, scn.route.polyline
    steps = key_steps(scn.num_steps)
    in_range = np.zeros(len(steps), np.int64)
    lead = np.zeros(len(steps), bool)
    vehicle = a.cls == VEHICLE
    for j, t in enumerate(steps.tolist()):
        valid = a.valid[:, t]
        local = to_ego(a.xy[valid, t], e.xy[t], float(e.yaw[t]))
        inside = (
            (local[:, 0] >= BEV_X_RANGE[0])
            & (local[:, 0] <= BEV_X_RANGE[1])
            & (local[:, 1] >= BEV_Y_RANGE[0])
            & (local[:, 1] <= BEV_Y_RANGE[1])
        )
        in_range[j] = int(inside.sum())
        near = np.flatnonzero(valid)[inside & (local[:, 0] > 0) & vehicle[valid]]
        if len(near):
            dist, s, h = _project(a.xy[near, t], route)
            _, s_ego, _ = _project(e.xy[t : t + 1], route)
            ahead = s - s_ego[0]
            aligned = np.abs(np.angle(np.exp(1j * (a.yaw[near, t] - h)))) < cfg.lead_max_angle
            lead[j] = bool(
                ((dist < cfg.lane_half_width) & (ahead > 0) & (ahead <= cfg.lead_range) & aligned).any()
            )
    speed = np.linalg.norm(e.vel, axis=1)
    return Density(
        steps, in_range, lead, float(arc_length(e.xy)[-1]), float(np.mean(speed < cfg.stopped_speed))
    )
