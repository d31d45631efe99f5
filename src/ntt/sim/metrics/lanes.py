"""Which lanes a point is on, from the lane centerlines and ``lane_width`` (no lane polygons).

A point is **on lane i** when it lies within ``lane_width[i] / 2`` of lane i's centerline (its
projection clamped to the centerline, so the area of a lane is its centerline's band with
rounded ends). This stands in for nuPlan's lane and lane-connector polygons
(``route_extractor.py``). Only the segments near the drive are kept (:func:`lane_map`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.frames import wrap_angle
from ntt.scenario.schema import MapData
from ntt.sim.metrics.drive import Drive
from ntt.sim.metrics.segments import near_points, polyline_segments, project_on_segments


@dataclass
class LaneMap:
    """The lane segments near a drive. a, b (S, 2) segment ends, lane (S,) owner lane (sorted),
    arc0 (S,) arc length of the segment start along its lane (m), heading (S,) rad; per lane
    (L,): half_width (m), is_connector, road; successor (L, L) bool, lane j continues lane i;
    successors: the same lane graph as lists."""

    a: np.ndarray
    b: np.ndarray
    lane: np.ndarray
    arc0: np.ndarray
    heading: np.ndarray
    half_width: np.ndarray
    is_connector: np.ndarray
    road: np.ndarray
    successor: np.ndarray
    successors: list[list[int]]


@dataclass
class LaneProjection:
    """Points (N) against every lane (L): dist (N, L) m to its centerline (inf where none of its
    segments is near), arc (N, L) m the arc length of the projection along it, heading (N, L)
    rad the lane's direction there, on (N, L) bool the point is on the lane."""

    dist: np.ndarray
    arc: np.ndarray
    heading: np.ndarray
    on: np.ndarray


def lane_map(m: MapData, points: np.ndarray, margin: float) -> LaneMap:
    """The lanes of ``m`` with only the segments that may come within ``margin`` + half the widest
    lane of one of ``points`` (N, 2)."""
    num = m.num_lanes
    if num == 0:
        raise ValueError("the map has no lanes")
    width = np.asarray(m.lane_width, dtype=np.float64)
    if width.shape != (num,) or len(m.lane_successors) != num:
        got = f"lane_width {width.shape}, lane_successors {len(m.lane_successors)}"
        raise ValueError(f"the map's lane attributes must have one entry per lane ({num}), got {got}")
    a, b, lane, arc0 = polyline_segments(m.lanes)
    keep = near_points(a, b, points, margin + 0.5 * float(width.max()))
    successor = np.zeros((num, num), dtype=bool)
    for i, succ in enumerate(m.lane_successors):
        successor[i, succ] = True
    d = b[keep] - a[keep]
    return LaneMap(
        a=a[keep],
        b=b[keep],
        lane=lane[keep],
        arc0=arc0[keep],
        heading=np.arctan2(d[:, 1], d[:, 0]),
        half_width=0.5 * width,
        is_connector=np.asarray(m.lane_is_connector, dtype=bool),
        road=np.asarray(m.lane_road),
        successor=successor,
        successors=[list(s) for s in m.lane_successors],
    )


def project_on_lanes(lm: LaneMap, points: np.ndarray) -> LaneProjection:
    """Each of ``points`` (N, 2) against each lane: its nearest segment of that lane."""
    num_points, num_lanes = len(points), len(lm.half_width)
    dist = np.full((num_points, num_lanes), np.inf)
    arc = np.full((num_points, num_lanes), np.nan)
    heading = np.full((num_points, num_lanes), np.nan)
    if len(lm.lane):
        seg_dist, along = project_on_segments(points, lm.a, lm.b)
        lanes, starts = np.unique(lm.lane, return_index=True)
        ends = np.append(starts[1:], len(lm.lane))
        rows = np.arange(num_points)
        for lane, start, end in zip(lanes, starts, ends, strict=True):
            best = start + seg_dist[:, start:end].argmin(axis=1)
            dist[:, lane] = seg_dist[rows, best]
            arc[:, lane] = lm.arc0[best] + along[rows, best]
            heading[:, lane] = lm.heading[best]
    return LaneProjection(dist=dist, arc=arc, heading=heading, on=dist <= lm.half_width)


def in_one_lane(corner_on: np.ndarray, successor: np.ndarray) -> np.ndarray:
    """(T,) bool: are the ego's corners in common or connected lanes? nuPlan's
    ``extract_common_or_connecting_route_objs`` (``route_extractor.py``) on the lanes each corner
    is on, ``corner_on`` (T, 4, L) in the order front-left, rear-left, rear-right, front-right,
    with ``successor`` (L, L) bool (j continues i): False when a corner is on no lane; True when
    one lane holds all four, or when the rear corners are on one lane or one on a successor of
    the other's, and each front corner is on a lane of, or a predecessor of a lane of, the
    opposite rear corner or its successors, the two front corners sharing such a lane. Where it
    is False the ego spans several lanes or has a corner off every lane."""
    touched = np.flatnonzero(corner_on.any(axis=(0, 1)))
    if len(touched) == 0:
        return np.zeros(corner_on.shape[0], dtype=bool)
    fl, rl, rr, fr = np.moveaxis(corner_on[..., touched], 1, 0)  # (T, l) each
    succ = successor[np.ix_(touched, touched)].astype(np.float64)

    def outgoing(on: np.ndarray) -> np.ndarray:  # on a lane or a successor of one
        return on | (on @ succ > 0)

    def incoming(on: np.ndarray) -> np.ndarray:  # on a lane or a predecessor of one
        return on | (on @ succ.T > 0)

    common = (fl & rl & rr & fr).any(axis=1)
    rear = (rl & outgoing(rr)).any(axis=1) | (rr & outgoing(rl)).any(axis=1)
    front = (incoming(fl) & outgoing(rr) & incoming(fr) & outgoing(rl)).any(axis=1)
    every_corner_on_a_lane = corner_on.any(axis=2).all(axis=1)
    return every_corner_on_a_lane & (common | (rear & front))


def assign_lanes(lm: LaneMap, centre: LaneProjection, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lane each pose of a track is on (``centre``: its centres against the lanes, yaw (T,)),
    and its arc length along it.

    As nuPlan's ``get_route``: the lane of the previous pose is kept while the pose is on it,
    else one of its successors the pose is on, else the lane the pose is on whose direction is
    nearest the pose's heading (nuPlan re-searches the map there; the heading breaks the tie
    between overlapping junction connectors). Returns lane (T,) int, -1 where the pose is on no
    lane, and arc (T,) m, the arc length of the pose's projection on its lane (NaN where -1).
    """
    turn = np.abs(wrap_angle(yaw[:, None] - centre.heading))  # (T, L), NaN off the kept lanes
    lane_out = np.full(len(yaw), -1)
    prev = -1
    for t in range(len(yaw)):
        cand = np.flatnonzero(centre.on[t])
        if len(cand) == 0:
            prev = -1
            continue
        if prev >= 0 and centre.on[t, prev]:
            cand = np.array([prev])
        elif prev >= 0 and centre.on[t, lm.successors[prev]].any():
            cand = np.array([s for s in lm.successors[prev] if centre.on[t, s]])
        prev = int(cand[np.argmin(turn[t, cand])])
        lane_out[t] = prev
    arc = np.where(lane_out >= 0, centre.arc[np.arange(len(yaw)), np.maximum(lane_out, 0)], np.nan)
    return lane_out, arc


@dataclass
class EgoLanes:
    """Where the ego is on the lanes at each of the T steps: lane_map (the lanes near the drive),
    spans_lanes (T,) bool (the ego spans several lanes or has a corner off every lane), lane (T,)
    and arc (T,) from :func:`assign_lanes` for its centre, in_junction (T,) bool (its centre is on
    a junction connector)."""

    lane_map: LaneMap
    spans_lanes: np.ndarray
    lane: np.ndarray
    arc: np.ndarray
    in_junction: np.ndarray


def ego_lanes(drive: Drive) -> EgoLanes:
    """The :class:`EgoLanes` of a drive."""
    corners = drive.ego_corners()  # (T, 4, 2)
    reach = 0.5 * np.hypot(drive.ego_length, drive.ego_width)
    lm = lane_map(drive.map, np.vstack([drive.ego_xy, corners.reshape(-1, 2)]), reach)
    corner_on = project_on_lanes(lm, corners.reshape(-1, 2)).on.reshape(drive.num_steps, 4, -1)
    centre = project_on_lanes(lm, drive.ego_xy)
    lane, arc = assign_lanes(lm, centre, drive.ego_yaw)
    return EgoLanes(
        lane_map=lm,
        spans_lanes=~in_one_lane(corner_on, lm.successor),
        lane=lane,
        arc=arc,
        in_junction=(centre.on & lm.is_connector[None]).any(axis=1),
    )
