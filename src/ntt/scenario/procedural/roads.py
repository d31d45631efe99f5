"""Road segments between junction mouths: lanes, dividers, curbs, drivable strips, crossings
and parking slots (global frame, meters; right-hand traffic).

Lateral offsets are measured to the left of a road's reference line (u -> v). Direction 0
drives u -> v on the right of the reference (offsets -(k + 0.5) w), direction 1 drives v -> u
(offsets +(k + 0.5) w); lane k = 0 is the innermost lane, next to the solid centre divider.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ntt.geometry import arc_length
from ntt.scenario.procedural.network import RoadNetwork

PARKING_SPACING = 6.8  # distance between parking slots along a strip (m)
PARKING_CLEARANCE = 8.0  # no parking this close to a crossing (m)


def normals(poly: np.ndarray) -> np.ndarray:
    """(N, 2) unit left normals of a polyline (N >= 2; central-difference tangents, one-sided at
    the ends, as ``np.gradient``)."""
    t = np.empty_like(poly, dtype=np.float64)
    t[1:-1] = (poly[2:] - poly[:-2]) / 2.0
    t[0], t[-1] = poly[1] - poly[0], poly[-1] - poly[-2]
    t /= np.sqrt(t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1])[:, None]
    return np.stack([-t[:, 1], t[:, 0]], 1)


class RoadFrame:
    """Arc length / lateral coordinates along a reference polyline (meters, lateral to the left)."""

    def __init__(self, ref: np.ndarray):
        self.ref = ref
        self.cum = arc_length(ref)
        self.nrm = normals(ref)
        self.length = float(self.cum[-1])

    def offset(self, lateral: float) -> np.ndarray:
        """The reference shifted ``lateral`` meters to its left (negative: right)."""
        return self.ref + lateral * self.nrm

    def points(self, s: np.ndarray, lateral: float | np.ndarray) -> np.ndarray:
        """Points (len(s), 2) at arc lengths ``s`` (clamped to the line), shifted ``lateral`` to
        the left."""
        s = np.asarray(s, dtype=np.float64)
        cum = self.cum
        nn = np.stack([np.interp(s, cum, self.nrm[:, 0]), np.interp(s, cum, self.nrm[:, 1])], 1)
        nn /= np.linalg.norm(nn, axis=1, keepdims=True)
        on = np.clip(s, 0.0, cum[-1])
        at = np.stack([np.interp(on, cum, self.ref[:, 0]), np.interp(on, cum, self.ref[:, 1])], 1)
        return at + np.asarray(lateral)[..., None] * nn


@dataclass
class Roads:
    """Everything on road segments. ``road_lanes[e][d]``: lane ids of road e, direction d,
    innermost first. Crossing passages: lane ``passage_lane`` runs over crossing
    ``passage_crossing`` between its arc lengths ``passage_s0`` and ``passage_s1``."""

    lanes: list[np.ndarray] = field(default_factory=list)
    lane_width: list[float] = field(default_factory=list)
    lane_length: list[float] = field(default_factory=list)
    lane_left: list[int] = field(default_factory=list)
    lane_right: list[int] = field(default_factory=list)
    lane_road: list[int] = field(default_factory=list)
    road_lanes: list[tuple[list[int], list[int]]] = field(default_factory=list)
    dividers: list[np.ndarray] = field(default_factory=list)
    divider_solid: list[bool] = field(default_factory=list)
    boundaries: list[np.ndarray] = field(default_factory=list)
    drivable: list[np.ndarray] = field(default_factory=list)
    crossings: list[np.ndarray] = field(default_factory=list)
    crossing_road: list[tuple[int, int]] = field(default_factory=list)  # (road, end 0 = u / 1 = v)
    passage_lane: list[int] = field(default_factory=list)
    passage_crossing: list[int] = field(default_factory=list)
    passage_s0: list[float] = field(default_factory=list)
    passage_s1: list[float] = field(default_factory=list)
    parking: list[np.ndarray] = field(default_factory=list)  # (S_e, 3) slots x, y, yaw per road side
    frames: list[RoadFrame] = field(default_factory=list)  # per road, along its reference line


def _lanes_of_road(out: Roads, e: int, frame: RoadFrame, n: int, w: float) -> None:
    ids: tuple[list[int], list[int]] = ([], [])
    lateral = (np.arange(n) + 0.5) * w
    for d, side in enumerate((-1.0, 1.0)):
        lanes = frame.ref + side * lateral[:, None, None] * frame.nrm  # (n, N, 2)
        lengths = np.linalg.norm(np.diff(lanes, axis=1), axis=2).sum(1)
        first = len(out.lanes)
        for k in range(n):
            out.lanes.append(lanes[k] if d == 0 else lanes[k, ::-1])
            out.lane_length.append(float(lengths[k]))
            out.lane_width.append(w)
            out.lane_left.append(first + k - 1 if k > 0 else -1)
            out.lane_right.append(first + k + 1 if k < n - 1 else -1)
            out.lane_road.append(e)
            ids[d].append(first + k)
    out.road_lanes.append(ids)


def _crossings_of_road(out: Roads, e: int, frame: RoadFrame, half: float, cw: float, ends: list[int]) -> None:
    """Crossings lie where the road is straight (it bends only between its mouths)."""
    for end in ends:
        i, j = (0, 1) if end == 0 else (-1, -2)
        along = (frame.ref[j] - frame.ref[i]) / np.linalg.norm(frame.ref[j] - frame.ref[i])
        near = frame.ref[i] + np.array([[0.0], [cw]]) * along  # mouth, then the far edge
        side = half * frame.nrm[i]
        right, left = near - side, near + side
        if end == 1:
            right, left = right[::-1], left[::-1]
        c = len(out.crossings)
        out.crossings.append(np.concatenate([right, left[::-1]]))
        out.crossing_road.append((e, end))
        for d, lanes in enumerate(out.road_lanes[e]):
            for lane in lanes:
                lane_len = out.lane_length[lane]
                at_start = (end == 0) == (d == 0)  # this crossing is where the lane begins
                out.passage_lane.append(lane)
                out.passage_crossing.append(c)
                out.passage_s0.append(0.0 if at_start else lane_len - cw)
                out.passage_s1.append(cw if at_start else lane_len)


def _parking_of_road(out: Roads, frame: RoadFrame, inner: float, strip: float, cw: float) -> None:
    s = np.arange(cw + PARKING_CLEARANCE, frame.length - cw - PARKING_CLEARANCE, PARKING_SPACING)
    if len(s) == 0:
        return
    for side in (-1.0, 1.0):  # right side parks along u -> v, left side along v -> u
        both = frame.points(np.concatenate([s, s + 0.5]), side * (inner + strip / 2))
        xy, ahead = both[: len(s)], both[len(s) :]
        d = (ahead - xy) * (-side)
        yaw = np.arctan2(d[:, 1], d[:, 0])
        out.parking.append(np.concatenate([xy, yaw[:, None]], 1))


def build_roads(net: RoadNetwork, crossing_width: float) -> Roads:
    """Lanes, dividers, curbs, strips, crossings (at mouths of 3- and 4-way junctions) and
    parking slots of every road of ``net``."""
    out = Roads()
    deg = net.degree()
    half = net.half_width
    for e, ref in enumerate(net.reference):
        frame = RoadFrame(ref)
        out.frames.append(frame)
        n, w = int(net.lanes_per_dir[e]), float(net.lane_width[e])
        _lanes_of_road(out, e, frame, n, w)
        out.dividers.append(ref)
        out.divider_solid.append(True)
        for k in range(1, n):
            for side in (-1.0, 1.0):
                out.dividers.append(frame.offset(side * k * w))
                out.divider_solid.append(False)
        left, right = frame.offset(half[e]), frame.offset(-half[e])
        out.boundaries += [right, left[::-1]]  # each curb drawn with the road on its left
        out.drivable.append(np.concatenate([right, left[::-1]]))
        ends = [end for end, node in enumerate(net.edges[e]) if deg[node] >= 3]
        _crossings_of_road(out, e, frame, float(half[e]), crossing_width, ends)
        if net.parking[e]:
            _parking_of_road(out, frame, n * w, float(net.shoulder[e]), crossing_width)
    return out
