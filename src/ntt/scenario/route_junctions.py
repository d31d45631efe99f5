"""The junctions a route passes and the legal exits of each, from the route and the lane graph.

Global frame, meters. Reads ``Route.lanes``, ``Route.polyline`` and the lane graph of
:class:`~ntt.scenario.schema.MapData` only (no ego track).

route junction
    A maximal run of consecutive junction connectors (``lane_is_connector``) in ``Route.lanes``
    with a road lane before it (the *approach lane*) and one after it (the route's *exit lane*);
    a run at either end of the lane list has no known approach or exit and is left out. Along
    the route polyline it spans [``entry_s``, ``exit_s``]: the arc lengths of the projections
    of the run's first connector's start and last connector's end, each searched from the
    previous junction's exit on. A run whose connector start lies farther than
    ``max_offset_m`` from the polyline is not on the route (a lane route that does not
    match the path) and is left out.
legal exits
    The *approach road*: the approach lane and its same-direction neighbours, transitively
    (``lane_left`` / ``lane_right``). A *movement* is a chain of connectors from a lane of the
    approach road along successors, at most ``MAX_CONNECTORS`` connectors, to the first road
    lane (its *exit lane*). An *exit* is a road the movements reach: the ``lane_road`` of their
    exit lanes (``-1 - lane`` where the source does not know the road). An exit on the approach
    lane's own road (a U-turn) is not one. The route's exit is the exit of the route's exit
    lane; where no movement reaches it (a lane route that skips through the graph) the junction
    gets no exits at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.geometry import arc_length
from ntt.scenario.schema import MapData, Route

MAX_CONNECTORS = 4  # longest chain of connector lanes followed through one junction


@dataclass
class Movement:
    """source: the approach-road lane it leaves; connectors: the connector lanes from there to
    the exit lane, in order; exit_lane: the road lane they lead to."""

    source: int
    connectors: list[int]
    exit_lane: int


@dataclass
class JunctionExit:
    """road: the exit's id (see the module docstring); movements: every legal movement into it."""

    road: int
    movements: list[Movement]


@dataclass
class RouteJunction:
    """A junction on the route. entry_s, exit_s: arc lengths (m) along the route polyline of
    its entry and exit; entry_xy (2,): the entry (start of the route's first connector);
    approach: the approach road's lanes, the route's approach lane first; exits: the legal
    exits, the route's exit first, then the others by ascending road id (empty: unknown)."""

    entry_s: float
    exit_s: float
    entry_xy: np.ndarray
    approach: list[int]
    exits: list[JunctionExit]


def exit_road(m: MapData, lane: int) -> int:
    """The exit id of a road lane: its ``lane_road``, or ``-1 - lane`` where that is unknown."""
    road = int(m.lane_road[lane])
    return road if road >= 0 else -1 - lane


def same_direction_lanes(m: MapData, lane: int) -> list[int]:
    """``lane`` and its left / right neighbours, transitively: ``lane`` first, then the left
    ones outwards, then the right ones outwards."""
    out = [lane]
    for side in (m.lane_left, m.lane_right):
        j = int(side[lane])
        while j >= 0 and j not in out:
            out.append(j)
            j = int(side[j])
    return out


def movements_from(m: MapData, lanes: list[int]) -> list[Movement]:
    """Every movement (see the module docstring) leaving one of the road lanes ``lanes``, in
    depth-first order of the successor lists."""
    out: list[Movement] = []

    def walk(source: int, chain: list[int]) -> None:
        for nxt in m.lane_successors[chain[-1]]:
            if not m.lane_is_connector[nxt]:
                out.append(Movement(source, list(chain), int(nxt)))
            elif len(chain) < MAX_CONNECTORS and nxt not in chain:
                walk(source, [*chain, int(nxt)])

    for lane in lanes:
        for c in m.lane_successors[lane]:
            if m.lane_is_connector[c]:
                walk(int(lane), [int(c)])
    return out


def junction_exits(m: MapData, approach: list[int], route_exit_lane: int) -> list[JunctionExit]:
    """The legal exits of the approach road ``approach`` (approach lane first), the exit of
    ``route_exit_lane`` first; empty when no movement reaches that exit."""
    own = exit_road(m, approach[0])
    by_road: dict[int, list[Movement]] = {}
    for mv in movements_from(m, approach):
        road = exit_road(m, mv.exit_lane)
        if road != own:
            by_road.setdefault(road, []).append(mv)
    first = exit_road(m, route_exit_lane)
    if first not in by_road:
        return []
    return [JunctionExit(r, by_road[r]) for r in [first, *sorted(set(by_road) - {first})]]


def _project_from(poly: np.ndarray, cum: np.ndarray, p: np.ndarray, s_min: float) -> tuple[float, float]:
    """(distance, arc length) of the projection of ``p`` (2,) onto the part of ``poly`` (N, 2)
    (cumulative arc ``cum`` (N,)) from arc length ``s_min`` on."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ab2 = np.maximum((ab**2).sum(1), 1e-12)
    t = np.clip(((p - a) * ab).sum(1) / ab2, 0.0, 1.0)
    s = cum[:-1] + t * np.sqrt(ab2)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    d = np.where(s >= s_min, d, np.inf)
    k = int(np.argmin(d))
    return float(d[k]), float(max(s[k], s_min))


def route_junctions(route: Route, m: MapData, max_offset_m: float = 5.0) -> list[RouteJunction]:
    """The junctions of ``route`` in driving order (see the module docstring)."""
    lanes = [int(lane) for lane in route.lanes]
    poly = np.asarray(route.polyline, dtype=np.float64)
    if len(poly) < 2:
        return []
    cum = arc_length(poly)
    out: list[RouteJunction] = []
    s_min, k = 0.0, 1
    while k < len(lanes):
        if not m.lane_is_connector[lanes[k]] or m.lane_is_connector[lanes[k - 1]]:
            k += 1
            continue
        end = k
        while end < len(lanes) and m.lane_is_connector[lanes[end]]:
            end += 1
        if end == len(lanes):
            break
        run = lanes[k:end]
        entry_xy = np.asarray(m.lanes[run[0]][0], dtype=np.float64)
        dist, entry_s = _project_from(poly, cum, entry_xy, s_min)
        if dist <= max_offset_m:
            exit_s = _project_from(poly, cum, np.asarray(m.lanes[run[-1]][-1], np.float64), entry_s)[1]
            approach = same_direction_lanes(m, lanes[k - 1])
            exits = junction_exits(m, approach, lanes[end])
            out.append(RouteJunction(entry_s, exit_s, entry_xy, approach, exits))
            s_min = exit_s
        k = end + 1
    return out
