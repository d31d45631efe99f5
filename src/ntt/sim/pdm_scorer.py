"""PDM-Closed's metric terms: nuPlan's closed-loop metrics on each simulated proposal against the
constant-velocity forecast (tuplan_garage ``scoring/pdm_scorer.py``, ``pdm_scorer_utils.py``),
vectorized over R routes x P proposals x T poses; their aggregate is :mod:`ntt.sim.pdm_scores`.

- no at-fault collision: 0 with a vehicle, pedestrian or cyclist, 0.5 with an obstacle, the worst
  over the collisions (tuplan_garage's minimum; nuPlan's drive metric gives 0 for two obstacles);
- driving direction: 1 / 0.5 / 0 for a longest stretch driven in oncoming traffic below 2 m, below
  6 m, above (tuplan_garage's contiguous stretches; nuPlan: any 1 s window);
- TTC within bound and comfort (weighted terms).

A collision is classified at its first overlapping pose as in nuPlan (:mod:`ntt.sim.metrics.collisions`:
stopped ego, stopped track, rear, front, lateral; lateral ones at fault while the ego spans lanes or
is off the drivable area). TTC follows tuplan_garage: at each pose the ego box is projected at its
constant velocity ``ttc_offsets_s`` ahead against the forecast then; an agent's first such overlap
fails the TTC when the agent is ahead (bearing below ``ahead_angle_deg``), or not behind while the
ego spans lanes, is off the drivable area or in a junction; otherwise the agent is ignored from
then on. Comfort is :mod:`ntt.sim.metrics.comfort`'s six checks along the proposal. Bearings are
measured from the box centre (nuPlan and tuplan_garage: the rear axle), as the drive's metrics do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.sim.metrics.collisions import bearing, segment_hits_box
from ntt.sim.metrics.comfort import signals_of, within_bounds
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.direction import driving_direction_compliance
from ntt.sim.pdm_forecast import Forecast
from ntt.vocabulary import OBSTACLE


@dataclass
class EgoPoses:
    """The simulated proposals: xy (R, P, T, 2) m box centre, yaw (R, P, T) rad, speed (R, P, T)
    m/s; length, width of the ego box (m); corners (R, P, T, 4, 2) FL, RL, RR, FR."""

    xy: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    length: float
    width: float

    def corners(self, shift: np.ndarray | float = 0.0) -> np.ndarray:
        """The box corners, the centres moved ``shift`` (R, P, T) s ahead at constant velocity."""
        heading = np.stack([np.cos(self.yaw), np.sin(self.yaw)], -1)
        xy = self.xy + (np.asarray(shift) * self.speed)[..., None] * heading
        return box_corners(xy, self.yaw, np.asarray(self.length), np.asarray(self.width))


def _near(ego: EgoPoses, fc: Forecast, shift: int) -> tuple[np.ndarray, ...]:
    """Index arrays (r, p, a, t) of the ego pose at t (moved ``shift`` steps ahead) and the
    forecast box at t + shift whose centres are within their half diagonals' sum."""
    t = ego.xy.shape[2]
    heading = np.stack([np.cos(ego.yaw), np.sin(ego.yaw)], -1)
    xy = ego.xy + (shift * fc.dt * ego.speed)[..., None] * heading  # (R, P, T, 2)
    agents = fc.xy[:, :, shift : shift + t]  # (R, A, T, 2)
    reach = 0.5 * (np.hypot(ego.length, ego.width) + np.hypot(fc.length, fc.width))  # (R, A)
    d2 = ((xy[:, :, None] - agents[:, None]) ** 2).sum(-1)  # (R, P, A, T)
    return np.nonzero((d2 <= (reach**2)[:, None, :, None]) & fc.valid[:, None, :, None])


def _overlaps(ego: EgoPoses, fc: Forecast, shift: int) -> np.ndarray:
    """(R, P, A, T) bool: the ego box at t, moved ``shift`` steps ahead, overlaps box a at t + shift."""
    r, p, a, t = _near(ego, fc, shift)
    out = np.zeros((*ego.yaw.shape[:2], fc.xy.shape[1], ego.yaw.shape[2]), dtype=bool)
    if len(r):
        mine = ego.corners(shift * fc.dt)[r, p, t]
        other = box_corners(fc.xy[r, a, t + shift], fc.yaw[r, a], fc.length[r, a], fc.width[r, a])
        out[r, p, a, t] = boxes_overlap(mine, other)
    return out


def no_at_fault_collisions(
    ego: EgoPoses, fc: Forecast, lateral_at_fault: np.ndarray, cfg: ClosedLoopMetricConfig
) -> np.ndarray:
    """(R, P) the NC multiplier; ``lateral_at_fault`` (R, P, T): the ego spans lanes or is off the
    drivable area (a lateral collision there is at fault)."""
    hits = _overlaps(ego, fc, 0)
    r, p, a = np.nonzero(hits.any(-1))
    t = hits[r, p, a].argmax(-1)
    ego_stopped = ego.speed[r, p, t] <= cfg.stopped_speed_mps
    track_stopped = (fc.speed[r, a] <= cfg.stopped_speed_mps) | (fc.cls[r, a] == OBSTACLE)
    agent_xy = fc.xy[r, a, t]
    behind = bearing(ego.xy[r, p, t], ego.yaw[r, p, t], agent_xy) > np.deg2rad(cfg.behind_angle_deg)
    corners = ego.corners()[r, p, t]
    front = segment_hits_box(
        corners[:, 0], corners[:, 3], agent_xy, fc.yaw[r, a], fc.length[r, a], fc.width[r, a]
    )
    at_fault = ~ego_stopped & (track_stopped | (~behind & (front | lateral_at_fault[r, p, t])))
    score = np.ones(ego.yaw.shape[:2])
    value = np.where(fc.cls[r, a] == OBSTACLE, 0.5, 0.0)
    np.minimum.at(score, (r[at_fault], p[at_fault]), value[at_fault])
    return score


def time_to_collision_ok(
    ego: EgoPoses, fc: Forecast, sideways: np.ndarray, steps: tuple[int, ...], cfg: ClosedLoopMetricConfig
) -> np.ndarray:
    """(R, P) 1.0 where no agent's first projected overlap (at the ``steps`` projections of each
    pose) fails the TTC, else 0.0; ``sideways`` (R, P, T): the ego spans lanes, is off the drivable
    area or in a junction."""
    moving = (ego.speed >= cfg.ttc_stopped_speed_mps)[:, :, None]  # (R, P, 1, T)
    hits = np.stack([_overlaps(ego, fc, k) & moving for k in steps], -1)  # (R, P, A, T, K)
    flat = hits.reshape(*hits.shape[:3], -1)
    r, p, a = np.nonzero(flat.any(-1))
    first = flat[r, p, a].argmax(-1)
    t, k = np.divmod(first, len(steps))
    angle = bearing(ego.xy[r, p, t], ego.yaw[r, p, t], fc.xy[r, a, t + np.asarray(steps)[k]])
    ahead = angle < np.deg2rad(cfg.ahead_angle_deg)
    not_behind = ~(angle > np.deg2rad(cfg.behind_angle_deg))
    fails = ahead | (sideways[r, p, t] & not_behind)
    out = np.ones(ego.yaw.shape[:2])
    out[r[fails], p[fails]] = 0.0
    return out


def comfortable(speed: np.ndarray, yaw: np.ndarray, dt: float, cfg: ClosedLoopMetricConfig) -> np.ndarray:
    """(...) 1.0 where the six comfort signals (:func:`ntt.sim.metrics.comfort.signals_of`, along
    the last axis of ``speed`` / ``yaw`` (..., T)) stay inside their bounds, else 0.0."""
    checks = within_bounds(signals_of(speed, yaw, dt, cfg), cfg).values()
    return np.logical_and.reduce(list(checks)).astype(np.float64)


def driving_direction(xy: np.ndarray, oncoming: np.ndarray, cfg: ClosedLoopMetricConfig) -> np.ndarray:
    """(...) DDC of tracks ``xy`` (..., T, 2) with ``oncoming`` (..., T) poses: the longest run of
    oncoming poses' step lengths (tuplan_garage's splits), scored by
    :func:`ntt.sim.metrics.direction.driving_direction_compliance`."""
    step = np.zeros(oncoming.shape)
    step[..., 1:] = np.linalg.norm(np.diff(xy, axis=-2), axis=-1)
    cum = np.cumsum(np.where(oncoming, step, 0.0), axis=-1)
    since = np.maximum.accumulate(np.where(oncoming, 0.0, cum), axis=-1)  # cum at the run's start
    longest = (cum - since).max(-1)
    return np.vectorize(lambda m: driving_direction_compliance(float(m), cfg))(longest).astype(np.float64)
