"""At-fault collisions: nuPlan's ``no_ego_at_fault_collisions`` (``no_ego_at_fault_collisions.py``,
``collision_utils.py``, ``idm/utils.py``; thresholds from
``no_ego_at_fault_collisions_statistics.yaml``).

A collision with an agent starts at the first step the ego box and the agent's box overlap
(separating axes, touching counts); as in nuPlan, the ego collides with an agent at most once in
a drive, so a continuing (or repeated) overlap with it is the same collision. It is classified at
that step, in nuPlan's order:

1. STOPPED_EGO: the ego's speed is at or below ``stopped_speed_mps`` (not at fault);
2. STOPPED_TRACK: the agent is stopped (an obstacle always is; others at or below the speed);
   at fault;
3. ACTIVE_REAR: the agent's centre lies behind the ego, its bearing from the ego heading above
   ``behind_angle_deg`` (not at fault);
4. ACTIVE_FRONT: the ego's front edge (front-left to front-right corner) touches the agent's
   box (at fault);
5. ACTIVE_LATERAL: otherwise; at fault only while the ego spans several lanes or has a corner
   off every lane (:func:`ntt.sim.metrics.lanes.in_one_lane` False).

nuPlan measures the bearing from the rear axle; here from the box centre (the Drive's
reference point)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.drive import Drive
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE


class CollisionType(IntEnum):
    """nuPlan's ``CollisionType``."""

    STOPPED_EGO = 0
    STOPPED_TRACK = 1
    ACTIVE_FRONT = 2
    ACTIVE_REAR = 3
    ACTIVE_LATERAL = 4


@dataclass
class Collisions:
    """The C collisions of a drive: agent (C,) index, step (C,) first overlapping step, kind (C,)
    CollisionType, at_fault (C,) bool, cls (C,) the agent's class (AGENT_CLASSES index)."""

    agent: np.ndarray
    step: np.ndarray
    kind: np.ndarray
    at_fault: np.ndarray
    cls: np.ndarray


def bearing(origin: np.ndarray, heading: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(N,) angle (rad, [0, pi]) between the heading (N,) at ``origin`` (N, 2) and the direction
    to ``target`` (N, 2); NaN where the target is the origin (neither ahead nor behind)."""
    d = target - origin
    norm = np.hypot(d[:, 0], d[:, 1])
    cos = (np.cos(heading) * d[:, 0] + np.sin(heading) * d[:, 1]) / np.where(norm > 0, norm, np.nan)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def agent_speed(drive: Drive) -> np.ndarray:
    """(A, T) speed of the agents (m/s); 0 for obstacles (nuPlan's static objects)."""
    a = drive.agents
    return np.where((a.cls == OBSTACLE)[:, None], 0.0, np.hypot(a.vel[..., 0], a.vel[..., 1]))


def box_overlaps(drive: Drive) -> np.ndarray:
    """(A, T) bool: the ego box and agent a's box overlap at step t (valid steps only)."""
    a = drive.agents
    ego_r = 0.5 * np.hypot(drive.ego_length, drive.ego_width)
    agent_r = 0.5 * np.hypot(a.length, a.width)
    gap = np.linalg.norm(a.xy - drive.ego_xy[None], axis=-1)
    ia, it = np.nonzero(a.valid & (gap <= ego_r + agent_r[:, None]))
    out = np.zeros(a.valid.shape, dtype=bool)
    if len(ia):
        ego = box_corners(
            drive.ego_xy[it], drive.ego_yaw[it], np.asarray(drive.ego_length), np.asarray(drive.ego_width)
        )
        other = box_corners(a.xy[ia, it], a.yaw[ia, it], a.length[ia], a.width[ia])
        out[ia, it] = boxes_overlap(ego, other)
    return out


def segment_hits_box(
    p0: np.ndarray, p1: np.ndarray, xy: np.ndarray, yaw: np.ndarray, length: np.ndarray, width: np.ndarray
) -> np.ndarray:
    """(N,) bool: does the segment p0 -> p1 (N, 2) touch the box (centre xy (N, 2), yaw, length,
    width (N,))? Liang-Barsky clipping in the box's frame."""
    c, s = np.cos(yaw), np.sin(yaw)

    def local(p: np.ndarray) -> np.ndarray:
        d = p - xy
        return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)

    q0, q1 = local(p0), local(p1)
    half = np.stack([0.5 * length, 0.5 * width], -1)
    lo, hi = np.zeros(len(p0)), np.ones(len(p0))
    for k in range(2):
        d = q1[:, k] - q0[:, k]
        moving = np.abs(d) > 1e-12
        t0 = np.where(moving, (-half[:, k] - q0[:, k]) / np.where(moving, d, 1.0), -np.inf)
        t1 = np.where(moving, (half[:, k] - q0[:, k]) / np.where(moving, d, 1.0), np.inf)
        lo = np.maximum(lo, np.minimum(t0, t1))
        hi = np.minimum(hi, np.maximum(t0, t1))
        outside = ~moving & (np.abs(q0[:, k]) > half[:, k])
        lo = np.where(outside, np.inf, lo)
    return lo <= hi


def find_collisions(
    drive: Drive, overlap: np.ndarray, spans_lanes: np.ndarray, cfg: ClosedLoopMetricConfig
) -> Collisions:
    """Every collision of the drive, classified (see the module docstring).

    overlap (A, T) from :func:`box_overlaps`; spans_lanes (T,) bool: the ego spans several lanes
    or has a corner off every lane."""
    hit = overlap.any(axis=1)
    agent = np.flatnonzero(hit)
    step = overlap[agent].argmax(axis=1)
    a = drive.agents
    ego_stopped = drive.ego_speed[step] <= cfg.stopped_speed_mps
    track_stopped = agent_speed(drive)[agent, step] <= cfg.stopped_speed_mps
    behind = bearing(drive.ego_xy[step], drive.ego_yaw[step], a.xy[agent, step]) > np.deg2rad(
        cfg.behind_angle_deg
    )
    corners = drive.ego_corners()[step]  # (C, 4, 2): FL, RL, RR, FR
    front = segment_hits_box(
        corners[:, 0], corners[:, 3], a.xy[agent, step], a.yaw[agent, step], a.length[agent], a.width[agent]
    )
    kind = np.select(
        [ego_stopped, track_stopped, behind, front],
        [
            CollisionType.STOPPED_EGO,
            CollisionType.STOPPED_TRACK,
            CollisionType.ACTIVE_REAR,
            CollisionType.ACTIVE_FRONT,
        ],
        CollisionType.ACTIVE_LATERAL,
    )
    at_fault = np.isin(kind, [CollisionType.STOPPED_TRACK, CollisionType.ACTIVE_FRONT]) | (
        (kind == CollisionType.ACTIVE_LATERAL) & spans_lanes[step]
    )
    return Collisions(agent=agent, step=step, kind=kind, at_fault=at_fault, cls=a.cls[agent])


def no_at_fault_collisions(c: Collisions, cfg: ClosedLoopMetricConfig) -> float:
    """nuPlan's NC multiplier: the product over the groups VRU (pedestrian, cyclist), vehicle and
    object (obstacle) of max(0, 1 - n / (max + 1)) with n the group's at-fault collisions and max
    its tolerance (0, 0, 1): 1 without one, 0.5 after one with an obstacle, 0 after one with a
    vehicle, pedestrian or cyclist or after two with obstacles."""
    cls = c.cls[c.at_fault]
    score = 1.0
    for group, tolerated in (
        ((PEDESTRIAN, CYCLIST), cfg.max_collisions_vru),
        ((VEHICLE,), cfg.max_collisions_vehicle),
        ((OBSTACLE,), cfg.max_collisions_object),
    ):
        score *= max(0.0, 1.0 - float(np.isin(cls, group).sum()) / (tolerated + 1))
    return score
