"""PDM-Closed's view of the other agents: each valid agent near the ego moved on at constant
velocity (tuplan_garage's ``PDMObservation``: static objects stay, agents move at their speed).

Differences from tuplan_garage: the velocity is the track's velocity vector (tuplan_garage moves an
agent along its heading, reversed when it drives backwards); the forecast is kept at every 0.1 s
step (tuplan_garage samples it every 0.2 s); and an agent whose box overlaps the ego's box now is
left out: that collision has happened already (the drive's score counts it once, as nuPlan), so
it must neither make every proposal score 0 nor stop the ego inside it for good (tuplan_garage
keeps a list of collided tracks for this, which it never fills).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.scenario.schema import Tracks
from ntt.vocabulary import OBSTACLE

FAR_M = 1e6  # padding boxes sit this far out, away from every query


@dataclass
class Forecast:
    """The A agents (padded) of R routes near the ego, at T steps ``dt`` apart from now (index 0).

    xy (R, A, T, 2) m, global frame, box centre; yaw (R, A) rad (held); vel (R, A, 2) m/s, global
    (0 for obstacles); length, width (R, A) m; cls (R, A) AGENT_CLASSES index; valid (R, A) bool
    (False: padding)."""

    xy: np.ndarray
    yaw: np.ndarray
    vel: np.ndarray
    length: np.ndarray
    width: np.ndarray
    cls: np.ndarray
    valid: np.ndarray
    dt: float

    @property
    def speed(self) -> np.ndarray:
        """(R, A) m/s."""
        return np.hypot(self.vel[..., 0], self.vel[..., 1])

    def corners(self) -> np.ndarray:
        """(R, A, T, 4, 2) box corners (front-left, rear-left, rear-right, front-right)."""
        t = self.xy.shape[2]
        yaw = np.repeat(self.yaw[..., None], t, -1)
        return box_corners(self.xy, yaw, self.length[..., None], self.width[..., None])


def forecast_agents(
    tracks: Sequence[Tracks],
    step: int,
    ego_xy: np.ndarray,
    ego_yaw: np.ndarray,
    ego_size: tuple[float, float],
    radius: float,
    num_steps: int,
    dt: float,
) -> Forecast:
    """The constant-velocity forecast of each route's agents valid at ``step`` whose reach over
    the forecast (centre distance minus speed x duration) is within ``radius`` m of the ego
    (``ego_xy`` (R, 2), ``ego_yaw`` (R,), box ``ego_size`` (length, width) m), less those whose
    box overlaps the ego's now; ``num_steps`` steps ``dt`` apart (index 0: now)."""
    duration = (num_steps - 1) * dt
    rows = []
    for r, tr in enumerate(tracks):
        vel = np.where((tr.cls == OBSTACLE)[:, None], 0.0, tr.vel[:, step])
        gap = np.linalg.norm(tr.xy[:, step] - ego_xy[r], axis=1) - np.hypot(*vel.T) * duration
        keep = np.flatnonzero(tr.valid[:, step] & (gap <= radius))
        ego = box_corners(ego_xy[r], np.asarray(ego_yaw[r]), np.asarray(ego_size[0]), np.asarray(ego_size[1]))
        box = box_corners(tr.xy[keep, step], tr.yaw[keep, step], tr.length[keep], tr.width[keep])
        keep = keep[~boxes_overlap(ego[None], box)]
        rows.append((keep, vel[keep]))
    num_routes, width = len(tracks), max([1] + [len(k) for k, _ in rows])
    xy = np.zeros((num_routes, width, num_steps, 2))
    yaw, length, size_w = (np.zeros((num_routes, width)) for _ in range(3))
    vel = np.zeros((num_routes, width, 2))
    cls = np.full((num_routes, width), OBSTACLE, dtype=np.int64)
    valid = np.zeros((num_routes, width), dtype=bool)
    times = dt * np.arange(num_steps)
    for r, ((keep, v), tr) in enumerate(zip(rows, tracks, strict=True)):
        n = len(keep)
        xy[r, :n] = tr.xy[keep, step][:, None] + v[:, None] * times[None, :, None]
        yaw[r, :n], length[r, :n], size_w[r, :n] = tr.yaw[keep, step], tr.length[keep], tr.width[keep]
        vel[r, :n], cls[r, :n], valid[r, :n] = v, tr.cls[keep], True
    length[~valid], size_w[~valid] = 1.0, 1.0  # padding: unit boxes, never valid
    xy[~valid] = FAR_M
    return Forecast(xy, yaw, vel, length, size_w, cls, valid, dt)


def select_agents(fc: Forecast, keep: np.ndarray) -> Forecast:
    """The forecast of the agents ``keep`` (R, A) bool only, padded to the most kept per route."""
    width = max(1, int(keep.sum(1).max(initial=0)))
    order = np.argsort(~keep, axis=1, kind="stable")[:, :width]  # kept agents first
    valid = np.take_along_axis(keep & fc.valid, order, 1)

    def take(x: np.ndarray) -> np.ndarray:
        return np.take_along_axis(x, order.reshape(*order.shape, *([1] * (x.ndim - 2))), 1)

    out = Forecast(
        take(fc.xy), take(fc.yaw), take(fc.vel), take(fc.length), take(fc.width), take(fc.cls), valid, fc.dt
    )
    out.xy[~valid] = FAR_M
    return out
