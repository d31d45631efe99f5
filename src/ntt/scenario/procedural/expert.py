"""The ego expert's plan: a route on the lane graph to a far destination, and the path it drives
(lane centerlines, with smooth lane changes where the route needs them). Global frame, meters.

Route search is Dijkstra over states (lane, arrived by a lane change?): a lane continues to its
successors at the cost of its length, and a long enough road lane changes to its left / right
neighbour at ``lane_change_cost`` (not twice in a row). The ego's desired speed is a factor
(``ego_speed_factor_*``) of each lane's speed limit; its *drive* is how far it would get in
``duration_s`` at that speed (curves and traffic only shorten it). The destination is a road
lane at least one drive at the start lane's desired speed plus a margin ahead, and the path
built to it must cover the drive; with probability ``turn_prob`` it is the candidate whose route
makes the most turns during most of that drive, so that turns are common.

A lane change from lane a to its neighbour b blends the two centerlines with the quintic
smoothstep 10u^3 - 15u^4 + 6u^5 over ``lane_change_length`` (zero lateral speed and
acceleration at both ends).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ntt.geometry import arc_length, interpolate_at
from ntt.scenario.procedural.style import TownStyle, TrafficConfig
from ntt.scenario.procedural.town import Town
from ntt.vocabulary import STRAIGHT

DRIVE_MARGIN = 40.0  # route length beyond the longest possible drive (m)
CANDIDATES = 10  # destinations examined for turns
START_TRIES = 30
LANE_END_CLEARANCE = 10.0  # a lane change ends at least this far before its lane ends (m)


class PlanningError(ValueError):
    """No feasible ego route in this town (should not happen for the shipped styles)."""


@dataclass
class EgoPlan:
    """polyline (R, 2) the whole route path; entries (lane, off, start, end) as in
    :class:`~ntt.scenario.procedural.paths.LaneEntries`; lanes the route's lane sequence; s0 (m),
    v0 (m/s) the initial arc length and speed; speed_factor: the desired speed / the lane's speed
    limit; drive (m) the drive's length (module docstring); lane changes: path arc length of each
    blend start, the target lane and its entry offset."""

    polyline: np.ndarray
    entries: list[tuple[int, float, float, float]]
    lanes: list[int]
    s0: float
    v0: float
    speed_factor: float
    drive: float
    lc_start: np.ndarray
    lc_lane: np.ndarray
    lc_off: np.ndarray


def _state_graph(town: Town, cfg: TrafficConfig) -> csr_matrix:
    m, n = town.map, town.map.num_lanes
    length = town.lane_length
    rows, cols, w = [], [], []
    for i, succ in enumerate(m.lane_successors):
        for j in succ:
            rows += [i, n + i]
            cols += [j, j]
            w += [length[i], length[i]]
    can = ~m.lane_is_connector & (length >= cfg.lane_change_min_length + 2 * LANE_END_CLEARANCE)
    for side in (m.lane_left, m.lane_right):
        src = np.flatnonzero(can & (side >= 0))
        rows += list(src)
        cols += list(n + side[src])
        w += [cfg.lane_change_cost] * len(src)
    return csr_matrix((w, (rows, cols)), shape=(2 * n, 2 * n))


def _cut(poly: np.ndarray, a: float, b: float) -> np.ndarray:
    cum = arc_length(poly)
    inside = (cum > a + 1e-6) & (cum < b - 1e-6)
    return np.concatenate([interpolate_at(poly, [a]), poly[inside], interpolate_at(poly, [b])])


def _states_to(pred: np.ndarray, goal: int) -> list[int]:
    states = [goal]
    while pred[states[-1]] >= 0:
        states.append(int(pred[states[-1]]))
    return states[::-1]


def _build_path(rng: np.random.Generator, town: Town, cfg: TrafficConfig, states: list[int], s0: float):
    """(polyline, entries, lanes, lane changes) along the state sequence, or None if a lane
    change does not fit on its lane."""
    n = town.map.num_lanes
    lanes = [s % n for s in states]
    pieces, entries, lcs = [], [], []
    path_s, q_enter, win_start = 0.0, 0.0, 0.0
    for k, lane in enumerate(lanes):
        poly, length = town.map.lanes[lane], float(town.lane_length[lane])
        if k + 1 < len(lanes) and states[k + 1] >= n:  # change to lanes[k + 1] on this lane
            target = lanes[k + 1]
            ratio = town.lane_length[target] / length
            q_min = max(q_enter, s0 if k == 0 else 0.0) + 5.0
            room = length - LANE_END_CLEARANCE - q_min
            span = min(cfg.lane_change_length, room)
            if span < cfg.lane_change_min_length:
                return None
            s_c = q_min + rng.uniform(0.0, 0.5) * (room - span)
            u = np.linspace(0.0, 1.0, int(span) + 2)
            a = interpolate_at(poly, s_c + u * span)
            b = interpolate_at(town.map.lanes[target], (s_c + u * span) * ratio)
            blend = a + (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None] * (b - a)
            blend_start = path_s + s_c - q_enter
            blend_end = blend_start + float(arc_length(blend)[-1])
            pieces += [_cut(poly, q_enter, s_c), blend[1:]]
            entries.append((lane, path_s - q_enter, win_start, blend_end))
            path_s, q_enter, win_start = blend_end, (s_c + span) * ratio, blend_start
            lcs.append((blend_start, target, path_s - q_enter))
        else:
            pieces.append(_cut(poly, q_enter, length) if q_enter > 0 else poly)
            entries.append((lane, path_s - q_enter, win_start, path_s + length - q_enter))
            path_s += length - q_enter
            q_enter, win_start = 0.0, path_s
    return np.concatenate(pieces), entries, lanes, lcs


def drive_length(
    entries: list[tuple[int, float, float, float]], speed: np.ndarray, s0: float, duration: float
) -> float:
    """How far (m) a path with ``entries`` takes a vehicle from arc length ``s0`` in ``duration``
    (s) at ``speed`` (L,) m/s on each lane (the lower one where two lanes' windows overlap)."""
    cuts = np.unique(np.maximum([x for e in entries for x in e[2:]], s0))
    mid = (cuts[:-1] + cuts[1:]) / 2
    v = np.full(len(mid), np.inf)
    for lane, _, a, b in entries:
        on = (mid > a) & (mid < b)
        v[on] = np.minimum(v[on], speed[lane])
    t = np.concatenate([[0.0], np.cumsum(np.diff(cuts) / v)])
    if t[-1] <= duration:
        return float(cuts[-1] - s0)
    k = int(np.searchsorted(t, duration, side="right")) - 1  # t[k] <= duration < t[k + 1]
    return float(cuts[k] + (duration - t[k]) * v[k] - s0)


def _turns_during(town: Town, states: list[int], dist: np.ndarray, horizon: float) -> int:
    n = town.map.num_lanes
    return sum(1 for s in states if town.lane_turn[s % n] != STRAIGHT and dist[s] < horizon)


def plan_ego(rng: np.random.Generator, town: Town, style: TownStyle, cfg: TrafficConfig) -> EgoPlan:
    """Draw the ego's start, speed and destination and plan its path (see module docstring)."""
    graph = _state_graph(town, cfg)
    road = np.flatnonzero(~town.map.lane_is_connector & (town.lane_length >= 50.0))
    if len(road) == 0:
        raise PlanningError(f"style {style.name!r}: no road lane is 50 m long")
    for _ in range(START_TRIES):
        start = int(rng.choice(road))
        length = float(town.lane_length[start])
        factor = rng.uniform(cfg.ego_speed_factor_min, cfg.ego_speed_factor_max)
        v_des = factor * float(town.speed_limit[start])
        v0 = v_des * rng.uniform(0.6, 0.9)
        s_hi = length - v0**2 / (2 * cfg.comfort_decel) - style.crossing_width - cfg.request_margin
        if s_hi < 5.0:
            continue
        s0 = rng.uniform(5.0, s_hi)
        dist, pred = dijkstra(graph, indices=start, return_predecessors=True)
        drive = v_des * cfg.duration_s
        need = s0 + drive + DRIVE_MARGIN
        reach = dist + np.tile(town.lane_length, 2)
        ok = np.isfinite(dist) & (reach >= need) & (reach <= need + 250.0)
        ok &= ~np.tile(town.map.lane_is_connector, 2)
        cands = np.flatnonzero(ok)
        if len(cands) == 0:
            continue
        cands = rng.permutation(cands)[:CANDIDATES]
        routes = [_states_to(pred, int(c)) for c in cands]
        if rng.random() < style.turn_prob:
            turns = [_turns_during(town, r, dist, s0 + 0.8 * drive) for r in routes]
            routes = [routes[int(np.argmax(turns))]] + routes
        for states in routes:
            built = _build_path(rng, town, cfg, states, s0)
            if built is None:
                continue
            poly, entries, lanes, lcs = built
            covers = drive_length(entries, factor * town.speed_limit, s0, cfg.duration_s)
            if arc_length(poly)[-1] < s0 + covers + 10.0:
                continue
            lc = np.array(lcs, dtype=np.float64).reshape(-1, 3)
            return EgoPlan(
                poly,
                entries,
                lanes,
                s0,
                v0,
                factor,
                covers,
                lc[:, 0],
                lc[:, 1].astype(np.int64),
                lc[:, 2],
            )
    raise PlanningError(f"style {style.name!r}: no ego route of {cfg.duration_s} s found")
