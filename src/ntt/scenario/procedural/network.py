"""The road network of a town: a perturbed grid of junctions joined by roads (global frame,
x east, y north, meters).

Each road (graph edge ``u -> v``) has the same number of lanes in both directions, one lane
width, a speed limit (drawn for its number of lanes: residential streets to arterials), and a
shoulder (a parking strip or a gutter) between its outermost lane and the curb.
Its *reference line* (the divider between the two directions) runs from the junction mouth at
``u`` to the mouth at ``v``; a curved road bends smoothly in between (lateral offset
``A sin^2(pi q)``, flat at both mouths, so every road meets its junction straight), no tighter
than ``min_curve_radius`` nor than its speed limit allows at ``curve_design_accel``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.procedural.style import TownStyle

REFERENCE_SPACING = 2.5  # vertex spacing of the reference lines (m)


@dataclass
class RoadNetwork:
    """nodes (N, 2) junction centres; edges (E, 2) node ids (u, v); per road (E,):
    lanes_per_dir, lane_width (m), shoulder (m), parking (bool), speed_limit (m/s); setback (N,)
    distance from a junction centre to its road mouths (m); reference: E polylines (n, 2),
    mouth u -> mouth v."""

    nodes: np.ndarray
    edges: np.ndarray
    lanes_per_dir: np.ndarray
    lane_width: np.ndarray
    shoulder: np.ndarray
    parking: np.ndarray
    setback: np.ndarray
    reference: list[np.ndarray]
    speed_limit: np.ndarray

    @property
    def half_width(self) -> np.ndarray:
        """(E,) reference line to curb (m)."""
        return self.lanes_per_dir * self.lane_width + self.shoulder

    def degree(self) -> np.ndarray:
        return np.bincount(self.edges.ravel(), minlength=len(self.nodes))


def _grid(rng: np.random.Generator, style: TownStyle) -> tuple[np.ndarray, np.ndarray]:
    nx, ny = style.grid_nodes
    if nx < 2 or ny < 2:
        raise ValueError(f"grid_nodes must be at least (2, 2), got {style.grid_nodes}")
    xs = np.concatenate([[0.0], np.cumsum(rng.uniform(style.block_min, style.block_max, nx - 1))])
    ys = np.concatenate([[0.0], np.cumsum(rng.uniform(style.block_min, style.block_max, ny - 1))])
    gx, gy = np.meshgrid(xs, ys)  # node id = iy * nx + ix
    nodes = np.stack([gx.ravel(), gy.ravel()], 1) + rng.uniform(-1, 1, (nx * ny, 2)) * style.node_jitter
    ids = np.arange(nx * ny).reshape(ny, nx)
    edges = np.concatenate(
        [
            np.stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()], 1),
            np.stack([ids[:-1].ravel(), ids[1:].ravel()], 1),
        ]
    )
    return nodes, edges


def _connected(n: int, edges: np.ndarray) -> bool:
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for u, v in edges:
        parent[find(int(u))] = find(int(v))
    return len({find(i) for i in range(n)}) == 1


def _remove_edges(rng: np.random.Generator, n: int, edges: np.ndarray, prob: float) -> np.ndarray:
    """Drop roads between two 4-way junctions (each becomes a T), keeping the town connected."""
    keep = np.ones(len(edges), bool)
    deg = np.bincount(edges.ravel(), minlength=n)
    draws = rng.random(len(edges))
    for e in rng.permutation(len(edges)):
        u, v = edges[e]
        if draws[e] < prob and deg[u] == 4 and deg[v] == 4:
            keep[e] = False
            if _connected(n, edges[keep]):
                deg[u] -= 1
                deg[v] -= 1
            else:
                keep[e] = True
    return edges[keep]


def _setbacks(style: TownStyle, nodes: np.ndarray, edges: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(N,) setback so that neighbouring arms' curbs meet outside the junction: for arms at an
    angle theta, max(half widths) / tan(theta / 2), plus the corner radius."""
    setback = np.zeros(len(nodes))
    for u in range(len(nodes)):
        inc = np.flatnonzero((edges == u).any(1))
        other = np.where(edges[inc, 0] == u, edges[inc, 1], edges[inc, 0])
        d = nodes[other] - nodes[u]
        ang = np.arctan2(d[:, 1], d[:, 0])
        order = np.argsort(ang)
        ang, h = ang[order], half[inc][order]
        gap = np.mod(np.roll(ang, -1) - ang, 2 * np.pi)
        hmax = np.maximum(h, np.roll(h, -1))
        sharp = gap < 0.95 * np.pi
        need = hmax[sharp] / np.tan(gap[sharp] / 2) if sharp.any() else np.zeros(1)
        setback[u] = max(float(need.max()), float(h.max())) + style.corner_radius
    return setback


def _reference(
    rng: np.random.Generator,
    style: TownStyle,
    a: np.ndarray,
    b: np.ndarray,
    ra: float,
    rb: float,
    speed_limit: float,
) -> np.ndarray:
    length = float(np.linalg.norm(b - a))
    d = (b - a) / length
    nrm = np.array([-d[1], d[0]])
    span = length - ra - rb
    q = np.linspace(ra, length - rb, max(2, int(np.ceil(span / REFERENCE_SPACING)) + 1))
    amp = 0.0
    if rng.random() < style.curve_prob:
        # max curvature of A sin^2(pi u) over the span is 2 pi^2 A / span^2
        radius = max(style.min_curve_radius, speed_limit**2 / style.curve_design_accel)
        amp = rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 1.0) * span**2 / (2 * np.pi**2 * radius)
        amp = float(np.clip(amp, -0.2 * span, 0.2 * span))
    offset = amp * np.sin(np.pi * (q - ra) / span) ** 2
    return a + q[:, None] * d + offset[:, None] * nrm


def build_network(rng: np.random.Generator, style: TownStyle) -> RoadNetwork:
    """A connected road network drawn from ``style`` with ``rng``."""
    if not np.isclose(sum(style.lane_count_probs), 1.0) or len(style.lane_counts) != len(
        style.lane_count_probs
    ):
        raise ValueError("lane_count_probs must match lane_counts and sum to 1")
    if min(style.lane_counts) < 1 or max(style.lane_counts) > len(style.speed_limits):
        raise ValueError(f"speed_limits must give a range for each of lane_counts {style.lane_counts}")
    nodes, edges = _grid(rng, style)
    edges = _remove_edges(rng, len(nodes), edges, style.remove_edge_prob)
    n_edges = len(edges)
    lanes = rng.choice(np.asarray(style.lane_counts), size=n_edges, p=np.asarray(style.lane_count_probs))
    width = rng.uniform(style.lane_width_min, style.lane_width_max, n_edges)
    parking = rng.random(n_edges) < style.parking_prob
    limit_u = rng.random(n_edges)  # where each road's speed limit lies in its lane count's range
    shoulder = np.where(parking, style.parking_width, style.gutter_width)
    length = np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)
    for _ in range(8):  # narrow the roads at junctions too crowded for their blocks
        setback = _setbacks(style, nodes, edges, lanes * width + shoulder)
        short = length - setback[edges[:, 0]] - setback[edges[:, 1]] < style.min_road_length
        if not short.any():
            break
        crowded = np.isin(edges, edges[short]).any(1) & (lanes > 1)
        if not crowded.any():
            raise ValueError(f"style {style.name!r}: blocks too small for its roads (raise block_min)")
        lanes = np.where(crowded, lanes - 1, lanes)
    else:
        raise ValueError(f"style {style.name!r}: blocks too small for its roads (raise block_min)")
    lo, hi = np.asarray(style.speed_limits, dtype=np.float64)[lanes - 1].T
    limit = lo + limit_u * (hi - lo)
    ref = [
        _reference(rng, style, nodes[u], nodes[v], setback[u], setback[v], float(lim))
        for (u, v), lim in zip(edges, limit, strict=True)
    ]
    return RoadNetwork(nodes, edges, lanes, width, shoulder, parking, setback, ref, limit)
