"""Junctions: the area between road mouths, its rounded curb corners and the connector lanes
for every legal movement, with the conflict relation the traffic uses to reserve them.

Global frame, meters. Curves are cubic Beziers leaving one mouth along its road and entering
the next along its road (handles of 0.39 x chord: a quarter circle for a right angle).

Movements from an incoming arm i to an outgoing arm j != i (no U-turns), classed by the turn
angle: straight (|angle| < 45 deg) maps lane k -> min(k, n_out - 1); a left turn runs from the
innermost lane to the innermost lane, a right turn from the outermost to the outermost; where
an arm has a single exit (a bend) every lane continues. An incoming lane left without any
movement (the middle lane of a T stem) turns to the exit of smallest angle, lanes aligned on
the side of the turn.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ntt.frames import wrap_angle
from ntt.scenario.procedural.network import RoadNetwork
from ntt.scenario.procedural.roads import Roads
from ntt.vocabulary import LEFT, RIGHT, STRAIGHT

CONNECTOR_POINTS = 16
CORNER_POINTS = 8
HANDLE = 0.39  # Bezier handle length / chord
CONFLICT_DISTANCE = 2.9  # connectors closer than this (m) cannot be used at the same time
CLEAR_MARGIN = 1.5  # a vehicle clears a conflict zone this far after its last close point (m)


@lru_cache(maxsize=8)
def _bernstein(n: int) -> np.ndarray:
    """(n, 4) cubic Bernstein basis at n parameters evenly spaced on [0, 1] (read-only)."""
    u = np.linspace(0.0, 1.0, n)[:, None]
    basis = np.concatenate([(1 - u) ** 3, 3 * (1 - u) ** 2 * u, 3 * (1 - u) * u**2, u**3], 1)
    basis.flags.writeable = False
    return basis


def bezier(p0: np.ndarray, t0: np.ndarray, p3: np.ndarray, t3: np.ndarray, n: int) -> np.ndarray:
    """(C, n, 2) cubic Beziers from p0 (C, 2) leaving along unit t0 to p3 arriving along t3."""
    k = HANDLE * np.linalg.norm(p3 - p0, axis=-1, keepdims=True)
    ctrl = np.stack([p0, p0 + k * t0, p3 - k * t3, p3], 1)  # (C, 4, 2)
    return np.einsum("nk,ckd->cnd", _bernstein(n), ctrl)


@dataclass
class Arm:
    road: int
    mouth: np.ndarray  # (2,) reference point at the mouth
    out_dir: np.ndarray  # (2,) unit, pointing away from the junction
    half: float  # reference to curb (m)
    incoming: list[int]  # lanes entering the junction, innermost first
    outgoing: list[int]  # lanes leaving it, innermost first


@dataclass
class Connectors:
    """C connector lanes: polylines (C, P, 2), from / to lane ids, turn class, junction node,
    conflict (C, C) bool, clear (C, C) m (see :func:`_conflicts`)."""

    polylines: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    turn: np.ndarray
    node: np.ndarray
    conflict: np.ndarray
    clear: np.ndarray


def arms_of(net: RoadNetwork, roads: Roads, u: int) -> list[Arm]:
    """The arms of junction ``u``, sorted counter-clockwise by direction."""
    arms = []
    for e in np.flatnonzero((net.edges == u).any(1)):
        ref = net.reference[e]
        at_u = net.edges[e, 0] == u
        mouth, nxt = (ref[0], ref[1]) if at_u else (ref[-1], ref[-2])
        d = (nxt - mouth) / np.linalg.norm(nxt - mouth)
        out_lanes, in_lanes = roads.road_lanes[e] if at_u else roads.road_lanes[e][::-1]
        arms.append(Arm(int(e), mouth, d, float(net.half_width[e]), in_lanes, out_lanes))
    arms.sort(key=lambda a: np.arctan2(a.out_dir[1], a.out_dir[0]))
    return arms


def _left(d: np.ndarray) -> np.ndarray:
    return np.array([-d[1], d[0]])


def junction_area(arms: list[Arm]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The junction polygon (counter-clockwise) and its curb corners, one per pair of arms."""
    right = [a.mouth - a.half * _left(a.out_dir) for a in arms]
    left = [a.mouth + a.half * _left(a.out_dir) for a in arms]
    nxt = list(range(1, len(arms))) + [0]
    corners = bezier(
        np.array(left),
        -np.array([a.out_dir for a in arms]),
        np.array([right[j] for j in nxt]),
        np.array([arms[j].out_dir for j in nxt]),
        CORNER_POINTS,
    )
    ring = [np.concatenate([right[i][None], corners[i][:-1]]) for i in range(len(arms))]
    return np.concatenate(ring), list(corners)


def _movements(arms: list[Arm]) -> list[tuple[int, int, int]]:
    """(incoming lane, outgoing lane, turn class) of every movement through one junction."""
    moves: list[tuple[int, int, int]] = []
    for i, a in enumerate(arms):
        exits = [j for j in range(len(arms)) if j != i]
        back = np.arctan2(-a.out_dir[1], -a.out_dir[0])
        turn = {
            j: float(wrap_angle(np.arctan2(arms[j].out_dir[1], arms[j].out_dir[0]) - back)) for j in exits
        }
        cls = {j: STRAIGHT if abs(t) < np.pi / 4 else (LEFT if t > 0 else RIGHT) for j, t in turn.items()}
        n_in = len(a.incoming)
        served = set()
        for j in exits:
            n_out = len(arms[j].outgoing)
            if len(exits) == 1 or cls[j] == STRAIGHT:
                pairs = [(k, min(k, n_out - 1)) for k in range(n_in)]
            elif cls[j] == LEFT:
                pairs = [(0, 0)]
            else:
                pairs = [(n_in - 1, n_out - 1)]
            moves += [(a.incoming[k], arms[j].outgoing[m], cls[j]) for k, m in pairs]
            served.update(k for k, _ in pairs)
        j = min(exits, key=lambda j: abs(turn[j]))
        n_out = len(arms[j].outgoing)
        for k in sorted(set(range(n_in)) - served):
            m = min(k, n_out - 1) if cls[j] == LEFT else max(0, n_out - n_in + k)
            moves.append((a.incoming[k], arms[j].outgoing[m], cls[j]))
    return moves


def _conflicts(pts: np.ndarray, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Conflicts among the C connectors of one junction: (C, C) bool, connectors that come
    closer than CONFLICT_DISTANCE or merge into one lane (connectors leaving the same lane never
    conflict: their vehicles queue); and (C, C) ``clear[i, j]``, the arc length along i after
    which a vehicle on i has left the zone it shares with j (m)."""
    c, p, _ = pts.shape
    flat = pts.reshape(-1, 2)
    sq = (flat**2).sum(1)
    d2 = sq[:, None] + sq[None, :] - 2.0 * flat @ flat.T
    near = (d2.reshape(c, p, c, p) < CONFLICT_DISTANCE**2).any(3)  # (C, P, C): point of i near j
    merge = dst[:, None] == dst[None, :]
    conflict = (near.any(1) & (src[:, None] != src[None, :])) | merge
    np.fill_diagonal(conflict, False)
    cum = np.concatenate([np.zeros((c, 1)), np.cumsum(np.linalg.norm(np.diff(pts, axis=1), axis=2), 1)], 1)
    clear = (near * cum[:, :, None]).max(1) + CLEAR_MARGIN
    clear = np.where(merge, cum[:, -1:] + CLEAR_MARGIN, clear)
    return conflict, np.where(conflict, clear, 0.0)


def build_junctions(
    net: RoadNetwork, roads: Roads, lanes: list[np.ndarray]
) -> tuple[list[np.ndarray], list[np.ndarray], Connectors]:
    """Junction polygons, curb corners and connectors of every junction of ``net``;
    ``lanes`` are the road lanes (their ends anchor the connectors)."""
    polygons, corners = [], []
    moves, nodes = [], []
    for u in range(len(net.nodes)):
        arms = arms_of(net, roads, u)
        poly, corner = junction_area(arms)
        polygons.append(poly)
        corners += corner
        m = _movements(arms)
        moves += m
        nodes += [u] * len(m)
    src, dst, turn = (np.array(col, dtype=np.int64) for col in zip(*moves, strict=True))
    node = np.array(nodes, dtype=np.int64)
    p0 = np.array([lanes[i][-1] for i in src])
    t0 = np.array([lanes[i][-1] - lanes[i][-2] for i in src])
    p3 = np.array([lanes[i][0] for i in dst])
    t3 = np.array([lanes[i][1] - lanes[i][0] for i in dst])
    t0 /= np.linalg.norm(t0, axis=1, keepdims=True)
    t3 /= np.linalg.norm(t3, axis=1, keepdims=True)
    pts = bezier(p0, t0, p3, t3, CONNECTOR_POINTS)
    conflict = np.zeros((len(src), len(src)), bool)
    clear = np.zeros((len(src), len(src)))
    for u in range(len(net.nodes)):
        idx = np.ix_(*(2 * [np.flatnonzero(node == u)]))
        conflict[idx], clear[idx] = _conflicts(pts[idx[0][:, 0]], src[idx[0][:, 0]], dst[idx[0][:, 0]])
    return polygons, corners, Connectors(pts, src, dst, turn, node, conflict, clear)
