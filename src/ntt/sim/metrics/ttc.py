"""Time to collision within bound: nuPlan's ``time_to_collision_within_bound.py`` (thresholds
from ``time_to_collision_within_bound_statistics.yaml``: 0.1 s step, 3 s horizon, 0.95 s).

At each step the ego and the agents are projected at constant velocity along their headings
(``ttc_step_s`` apart, strictly before ``ttc_horizon_s``); the step's TTC is the first projected
time at which the ego box overlaps an agent's box (inf if none). Agents considered: valid at the
step, not yet collided with the ego (a collision removes the agent from that step on), and
either ahead (bearing from the ego heading below ``ahead_angle_deg``) or, while the ego spans
several lanes, has a corner off every lane or is in a junction (its centre on a junction
connector), not behind (bearing not above ``behind_angle_deg``). No TTC while the ego is at or
below ``ttc_stopped_speed_mps``; the TTC is 0 at the step an at-fault collision starts. As nuPlan,
only agents whose box swept over the horizon (elongated along the heading by speed x horizon)
overlaps the ego's swept box are projected. The bearing is measured from the box centre (nuPlan:
the rear axle)."""

from __future__ import annotations

import numpy as np

from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.sim.metrics.collisions import Collisions, agent_speed, bearing
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.drive import Drive


def _swept_overlap(ego: tuple, other: tuple, horizon: float) -> np.ndarray:
    """Overlap of the boxes swept over ``horizon`` s; each box is (xy (P, 2), yaw, speed, length,
    width (P,)), swept along its heading: centre + speed x horizon / 2, length + speed x horizon."""
    corners = []
    for xy, yaw, speed, length, width in (ego, other):
        reach = speed * horizon
        direction = np.stack([np.cos(yaw), np.sin(yaw)], -1)
        corners.append(box_corners(xy + 0.5 * reach[:, None] * direction, yaw, length + reach, width))
    return boxes_overlap(corners[0], corners[1])


def time_to_collision(
    drive: Drive,
    collisions: Collisions,
    spans_lanes: np.ndarray,
    in_junction: np.ndarray,
    cfg: ClosedLoopMetricConfig,
) -> np.ndarray:
    """(T,) TTC per step (s; inf where no collision is projected within the horizon).

    spans_lanes (T,) bool: the ego spans several lanes or has a corner off every lane;
    in_junction (T,) bool: the ego's centre is on a junction connector."""
    a = drive.agents
    num_agents, num_steps = a.valid.shape
    ttc = np.full(num_steps, np.inf)
    ttc[collisions.step[collisions.at_fault]] = 0.0
    collided_from = np.full(num_agents, num_steps)
    collided_from[collisions.agent] = collisions.step
    steps = np.arange(num_steps)
    live = (
        a.valid
        & (steps[None] < collided_from[:, None])
        & (drive.ego_speed > cfg.ttc_stopped_speed_mps)[None]
        & (ttc > 0.0)[None]  # not at an at-fault collision step (TTC 0 there)
    )
    ia, it = np.nonzero(live)
    angle = bearing(drive.ego_xy[it], drive.ego_yaw[it], a.xy[ia, it])
    ahead = angle < np.deg2rad(cfg.ahead_angle_deg)
    not_behind = ~(angle > np.deg2rad(cfg.behind_angle_deg))
    speed = agent_speed(drive)
    # the swept boxes lie within reach + half diagonal of their start: a cheap bound first
    reach = (drive.ego_speed[it] + speed[ia, it]) * cfg.ttc_horizon_s
    radius = 0.5 * (np.hypot(drive.ego_length, drive.ego_width) + np.hypot(a.length[ia], a.width[ia]))
    close = np.linalg.norm(a.xy[ia, it] - drive.ego_xy[it], axis=1) <= reach + radius
    keep = close & (ahead | ((spans_lanes | in_junction)[it] & not_behind))
    ia, it = ia[keep], it[keep]
    ego_len = np.full(len(it), drive.ego_length)
    ego_wid = np.full(len(it), drive.ego_width)
    ego = (drive.ego_xy[it], drive.ego_yaw[it], drive.ego_speed[it], ego_len, ego_wid)
    other = (a.xy[ia, it], a.yaw[ia, it], speed[ia, it], a.length[ia], a.width[ia])
    relevant = _swept_overlap(ego, other, cfg.ttc_horizon_s)
    ia, it = ia[relevant], it[relevant]
    if len(it) == 0:
        return ttc
    num_proj = int(np.ceil(cfg.ttc_horizon_s / cfg.ttc_step_s - 1e-9)) - 1
    times = cfg.ttc_step_s * np.arange(1, num_proj + 1)  # (K,)

    def projected(xy: np.ndarray, yaw: np.ndarray, v: np.ndarray, length, width) -> np.ndarray:
        direction = np.stack([np.cos(yaw), np.sin(yaw)], -1)
        centres = xy[:, None] + (v[:, None, None] * times[None, :, None]) * direction[:, None]
        return box_corners(centres, np.repeat(yaw[:, None], len(times), 1), length, width)

    ego_boxes = projected(
        drive.ego_xy[it], drive.ego_yaw[it], drive.ego_speed[it], drive.ego_length, drive.ego_width
    )
    other_boxes = projected(
        a.xy[ia, it], a.yaw[ia, it], speed[ia, it], a.length[ia][:, None], a.width[ia][:, None]
    )
    hits = boxes_overlap(ego_boxes, other_boxes)  # (P, K)
    first = np.where(hits.any(axis=1), times[hits.argmax(axis=1)], np.inf)
    np.minimum.at(ttc, it, first)
    return ttc


def ttc_within_bound(ttc: np.ndarray, cfg: ClosedLoopMetricConfig) -> float:
    """1.0 when the TTC is above ``ttc_min_s`` at every step, else 0.0."""
    return float((ttc > cfg.ttc_min_s).all())
