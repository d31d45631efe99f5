"""The lane graph inferred from lane geometry, for sources that ship centerlines without it.

ScenarioNet's nuScenes conversion leaves entry / exit / neighbour lanes empty, so the graph is
rebuilt from the centerlines alone (global frame, meters, radians). **This is an approximation**:

successors
    Lane ``j`` continues lane ``i`` when the start of ``j`` lies within ``successor_gap_m`` of
    the end of ``i`` and the heading of ``j``'s first segment agrees with that of ``i``'s last
    segment within ``heading_tol_deg``.
left / right neighbours
    Probe lane ``i`` at its arc-length midpoint. A point of lane ``j`` (densified every
    ``probe_spacing_m``) abreast of the probe (longitudinal offset <= ``probe_spacing_m``),
    heading the same way (within ``heading_tol_deg``), at a lateral offset in
    [``neighbour_offset_min_m``, ``neighbour_offset_max_m``] makes ``j`` a candidate on that
    side (left = positive lateral offset, ego frame convention); the laterally nearest wins.
    Lanes and junction connectors are never neighbours of each other.
road ids
    Connected components of: the neighbour relation, the same test with opposite headings (the
    other direction of the road), and lanes that branch from or merge into one point (the
    connectors of one junction). Along a road the id changes wherever its lanes are split into
    segments; it is a road *segment* id, as :class:`ntt.scenario.schema.MapData` asks.

:func:`match_lanes` finds, for the poses of a path (e.g. the ego's logged drive), the nearest
lane by position and heading, kept consistent with the graph along the path; the ScenarioNet
reader uses it to list the lanes of the route. :func:`follow_lanes` continues a path from a
point on a lane along the graph (the straightest successor at each branch); validation extends
a short route with it, so that an extended route stays on the lanes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ntt.frames import wrap_angle
from ntt.geometry import arc_length, distinct_points, headings, interpolate_at, point_to_polyline


@dataclass(frozen=True)
class LaneGraphConfig:
    """Thresholds of the geometric lane-graph inference (defaults sized for nuScenes)."""

    successor_gap_m: float = 1.5  # end(i) to start(j) distance for j to continue i
    heading_tol_deg: float = 30.0  # heading agreement for successors, neighbours, matching
    neighbour_offset_min_m: float = 2.5  # lateral centerline offset of adjacent lanes ...
    neighbour_offset_max_m: float = 4.5  # ... about one lane width
    probe_spacing_m: float = 0.5  # lanes are densified at this spacing for the KD-tree
    match_radius_m: float = 5.0  # match_lanes: farthest lane point considered
    match_heading_weight_m: float = 5.0  # match_lanes: cost = distance + weight * |dheading| (m/rad)
    match_candidates: int = 64  # match_lanes: nearest lane points examined per pose
    match_successor_cost_m: float = 1.0  # match_lanes: cost of moving on to a successor lane
    match_neighbour_cost_m: float = 3.0  # ... of a lane change to a left / right neighbour
    match_jump_cost_m: float = 20.0  # ... of any other lane switch


@dataclass
class LaneGraph:
    """successors: L lists of lane indices; left / right / road: (L,) int64, -1 = no neighbour."""

    successors: list[list[int]]
    left: np.ndarray
    right: np.ndarray
    road: np.ndarray


@dataclass
class LanePoints:
    """All lanes densified: xy (P, 2), heading (P,) rad, lane (P,) lane index, and a KD-tree."""

    xy: np.ndarray
    heading: np.ndarray
    lane: np.ndarray
    tree: cKDTree


def densify(lanes: list[np.ndarray], spacing: float) -> LanePoints:
    """Points every <= ``spacing`` m along each lane (ends kept), with the local heading."""
    if spacing <= 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")
    xy, hd, idx = [], [], []
    for i, lane in enumerate(lanes):
        length = arc_length(lane)[-1]
        n = max(int(np.ceil(length / spacing)), 1) + 1
        pts = interpolate_at(lane, np.linspace(0.0, length, n))
        xy.append(pts)
        hd.append(headings(pts))
        idx.append(np.full(n, i, dtype=np.int64))
    xy_all = np.concatenate(xy) if xy else np.zeros((0, 2))
    return LanePoints(
        xy=xy_all,
        heading=np.concatenate(hd) if hd else np.zeros(0),
        lane=np.concatenate(idx) if idx else np.zeros(0, dtype=np.int64),
        tree=cKDTree(xy_all),
    )


def _end_poses(lanes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """start xy (L, 2), start heading (L,), end xy (L, 2), end heading (L,)."""
    start = np.array([lane[0] for lane in lanes])
    end = np.array([lane[-1] for lane in lanes])
    d_start = np.array([lane[1] - lane[0] for lane in lanes])
    d_end = np.array([lane[-1] - lane[-2] for lane in lanes])
    h_start = np.arctan2(d_start[:, 1], d_start[:, 0])
    h_end = np.arctan2(d_end[:, 1], d_end[:, 0])
    return start, h_start, end, h_end


def _close_pairs(a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """Index pairs (K, 2) (i, j), i into ``a``, j into ``b``, with |a_i - b_j| <= radius."""
    rows = cKDTree(a).query_ball_tree(cKDTree(b), r=radius)
    pairs = [(i, j) for i, js in enumerate(rows) for j in js]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def infer_successors(lanes: list[np.ndarray], cfg: LaneGraphConfig) -> list[list[int]]:
    """Successor lists (L lists of lane indices, ascending) from end-to-start proximity."""
    start, h_start, end, h_end = _end_poses(lanes)
    pairs = _close_pairs(end, start, cfg.successor_gap_m)
    i, j = pairs[:, 0], pairs[:, 1]
    keep = (i != j) & (np.abs(wrap_angle(h_start[j] - h_end[i])) <= np.radians(cfg.heading_tol_deg))
    succ: list[list[int]] = [[] for _ in lanes]
    for a, b in sorted(zip(i[keep].tolist(), j[keep].tolist(), strict=True)):
        succ[a].append(b)
    return succ


def _midpoints(lanes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Arc-length midpoint (L, 2) of each lane and the heading (L,) of the segment holding it."""
    mid, hd = [], []
    for lane in lanes:
        cum = arc_length(lane)
        k = min(int(np.searchsorted(cum, cum[-1] / 2.0, side="right")) - 1, len(lane) - 2)
        mid.append(interpolate_at(lane, np.array([cum[-1] / 2.0]))[0])
        d = lane[k + 1] - lane[k]
        hd.append(np.arctan2(d[1], d[0]))
    return np.array(mid), np.array(hd)


def _nearest_per_lane(i: np.ndarray, j: np.ndarray, key: np.ndarray, num_lanes: int) -> np.ndarray:
    """For each lane index in ``i``, the ``j`` with the smallest ``key``; (L,), -1 where none."""
    out = np.full(num_lanes, -1, dtype=np.int64)
    order = np.lexsort((key, i))
    first = np.unique(i[order], return_index=True)[1]
    out[i[order][first]] = j[order][first]
    return out


def infer_neighbours(
    lanes: list[np.ndarray], points: LanePoints, is_connector: np.ndarray, cfg: LaneGraphConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """left (L,), right (L,) neighbour indices (-1 none) and opposite-direction pairs (K, 2)."""
    num = len(lanes)
    mid, h_mid = _midpoints(lanes)
    near = points.tree.query_ball_point(mid, r=cfg.neighbour_offset_max_m + cfg.probe_spacing_m)
    i = np.repeat(np.arange(num), [len(p) for p in near])
    p = np.concatenate([np.asarray(q, dtype=np.int64) for q in near]) if num else np.zeros(0, np.int64)
    j = points.lane[p]
    c, s = np.cos(h_mid[i]), np.sin(h_mid[i])
    rel = points.xy[p] - mid[i]
    lon = c * rel[:, 0] + s * rel[:, 1]
    lat = -s * rel[:, 0] + c * rel[:, 1]  # > 0: left of lane i
    dh = wrap_angle(points.heading[p] - h_mid[i])
    tol = np.radians(cfg.heading_tol_deg)
    abreast = (
        (j != i)
        & (is_connector[i] == is_connector[j])
        & (np.abs(lon) <= cfg.probe_spacing_m)
        & (np.abs(lat) >= cfg.neighbour_offset_min_m)
        & (np.abs(lat) <= cfg.neighbour_offset_max_m)
    )
    same = abreast & (np.abs(dh) <= tol)
    opposite = abreast & (np.abs(wrap_angle(dh - np.pi)) <= tol)
    left_c, right_c = same & (lat > 0), same & (lat < 0)
    left = _nearest_per_lane(i[left_c], j[left_c], np.abs(lat[left_c]), num)
    right = _nearest_per_lane(i[right_c], j[right_c], np.abs(lat[right_c]), num)
    return left, right, np.stack([i[opposite], j[opposite]], axis=1)


def infer_roads(num_lanes: int, pairs: np.ndarray) -> np.ndarray:
    """Road ids (L,) int64: connected components of the undirected lane pairs (K, 2)."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(num_lanes, num_lanes))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def infer_lane_graph(
    lanes: list[np.ndarray], is_connector: np.ndarray | None = None, cfg: LaneGraphConfig | None = None
) -> LaneGraph:
    """The lane graph of centerlines ``lanes`` (each (N_i >= 2, 2), distinct consecutive points).

    ``is_connector`` (L,) bool marks junction connectors (never neighbours of ordinary lanes);
    None = no lane is a connector. See the module docstring for the rules.
    """
    cfg = cfg or LaneGraphConfig()
    if any(len(lane) < 2 for lane in lanes):
        raise ValueError("every lane needs at least 2 points")
    num = len(lanes)
    conn = np.zeros(num, dtype=bool) if is_connector is None else np.asarray(is_connector, dtype=bool)
    if conn.shape != (num,):
        raise ValueError(f"is_connector has shape {conn.shape}, expected ({num},)")
    if num == 0:
        empty = np.zeros(0, dtype=np.int64)
        return LaneGraph(successors=[], left=empty, right=empty.copy(), road=empty.copy())
    points = densify(lanes, cfg.probe_spacing_m)
    left, right, opposite = infer_neighbours(lanes, points, conn, cfg)
    start, _, end, _ = _end_poses(lanes)
    branch = np.concatenate(
        [_close_pairs(start, start, cfg.successor_gap_m), _close_pairs(end, end, cfg.successor_gap_m)]
    )
    branch = branch[conn[branch[:, 0]] == conn[branch[:, 1]]]
    idx = np.arange(num)
    pairs = np.concatenate(
        [
            np.stack([idx, left], 1)[left >= 0],
            np.stack([idx, right], 1)[right >= 0],
            opposite,
            branch,
        ]
    )
    return LaneGraph(infer_successors(lanes, cfg), left, right, infer_roads(num, pairs))


def _candidates(
    points: LanePoints, xy: np.ndarray, yaw: np.ndarray, cfg: LaneGraphConfig
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per pose: (lanes (C,), cost (C,) m) of the lanes near it heading its way; cost = distance
    + ``match_heading_weight_m`` * |heading difference| to the lane's best point."""
    k = min(cfg.match_candidates, len(points.xy))
    dist, idx = points.tree.query(xy, k=k, distance_upper_bound=cfg.match_radius_m)
    dist, idx = dist.reshape(len(xy), k), idx.reshape(len(xy), k)
    found = idx < len(points.xy)
    safe = np.where(found, idx, 0)
    dh = np.abs(wrap_angle(points.heading[safe] - yaw[:, None]))
    ok = found & (dh <= np.radians(cfg.heading_tol_deg))
    cost = dist + cfg.match_heading_weight_m * dh
    out = []
    for t in range(len(xy)):
        lane, c = points.lane[safe[t, ok[t]]], cost[t, ok[t]]
        order = np.lexsort((c, lane))
        first = np.unique(lane[order], return_index=True)[1]
        out.append((lane[order][first], c[order][first]))
    return out


def _switch_cost(a: int, b: int, graph: LaneGraph, cfg: LaneGraphConfig) -> float:
    if a == b:
        return 0.0
    if b in graph.successors[a]:
        return cfg.match_successor_cost_m
    if b in (graph.left[a], graph.right[a]) or a in (graph.left[b], graph.right[b]):
        return cfg.match_neighbour_cost_m
    return cfg.match_jump_cost_m


def match_lanes(
    points: LanePoints, graph: LaneGraph, xy: np.ndarray, yaw: np.ndarray, cfg: LaneGraphConfig | None = None
) -> np.ndarray:
    """The lane (T,) int64 of each pose (xy (T, 2) m, yaw (T,) rad) of a path; -1 where no lane
    within ``match_radius_m`` heads the pose's way (within ``heading_tol_deg``).

    Nearest lane by position and heading, made consistent along the path by a Viterbi pass:
    staying on a lane is free, moving to a successor / a neighbour / any other lane costs
    ``match_successor_cost_m`` / ``match_neighbour_cost_m`` / ``match_jump_cost_m``. This keeps
    the path on one lane where lanes overlap (the branches of a junction share their start).
    """
    cfg = cfg or LaneGraphConfig()
    xy, yaw = np.asarray(xy, dtype=np.float64), np.asarray(yaw, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or yaw.shape != (len(xy),):
        raise ValueError(f"expected xy (T, 2) and yaw (T,), got {xy.shape} and {yaw.shape}")
    out = np.full(len(xy), -1, dtype=np.int64)
    if len(points.xy) == 0:
        return out
    cand = _candidates(points, xy, yaw, cfg)
    steps = [t for t in range(len(xy)) if len(cand[t][0])]
    if not steps:
        return out
    total, back = cand[steps[0]][1], []
    for prev, t in zip(steps[:-1], steps[1:], strict=True):
        switch = np.array([[_switch_cost(a, b, graph, cfg) for b in cand[t][0]] for a in cand[prev][0]])
        acc = total[:, None] + switch
        back.append(np.argmin(acc, axis=0))
        total = acc.min(axis=0) + cand[t][1]
    k = int(np.argmin(total))
    for n in range(len(steps) - 1, -1, -1):
        out[steps[n]] = cand[steps[n]][0][k]
        if n:
            k = int(back[n - 1][k])
    return out


def follow_lanes(
    lanes: list[np.ndarray], successors: list[list[int]], lane: int, xy: np.ndarray, length: float
) -> tuple[np.ndarray, list[int]]:
    """The path (K, 2) from ``xy`` (2,) to its foot on lane ``lane`` and on along that lane, then
    at each lane end along the successor whose first segment turns least from the lane's last
    (never revisiting a lane), cut at ``length`` m of arc from ``xy`` (shorter where the graph
    ends); and the lanes it runs on, ``lane`` first. Consecutive points are distinct."""
    line = np.asarray(lanes[lane], dtype=np.float64)
    cum = arc_length(line)
    s = point_to_polyline(xy, line)[1]
    path = distinct_points(
        np.concatenate([np.asarray(xy, np.float64)[None], interpolate_at(line, [s]), line[cum > s]])
    )
    used = [lane]
    while arc_length(path)[-1] < length:
        nxt = [j for j in successors[used[-1]] if j not in used]
        if not nxt:
            break
        end_dir = headings(np.asarray(lanes[used[-1]], np.float64))[-1]
        turn = [abs(wrap_angle(headings(np.asarray(lanes[j], np.float64))[0] - end_dir)) for j in nxt]
        used.append(nxt[int(np.argmin(turn))])
        path = distinct_points(np.concatenate([path, np.asarray(lanes[used[-1]], np.float64)]))
    cum = arc_length(path)
    if cum[-1] > length:
        path = distinct_points(np.concatenate([path[cum < length], interpolate_at(path, [length])]))
    return path, used
