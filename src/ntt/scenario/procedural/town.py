"""A procedural town: road network -> :class:`ntt.scenario.schema.MapData` plus what the
simulation needs about it (lane lengths, turn classes, connector conflicts, crossings).

Global frame: x east, y north, meters. Lane ids: road lanes first (road by road, direction 0
then 1, innermost first), then the junction connectors. ``lane_road``: road e has id e (both
directions), junction u has id ``E + u``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.procedural.junctions import build_junctions
from ntt.scenario.procedural.network import RoadNetwork, build_network
from ntt.scenario.procedural.roads import Roads, build_roads
from ntt.scenario.procedural.style import TownStyle
from ntt.scenario.schema import MapData
from ntt.vocabulary import STRAIGHT

PASSAGES_PER_LANE = 2  # a road lane runs over at most one crossing at each end


@dataclass
class Town:
    """map            the MapData
    network, roads  the geometry it was built from (pedestrians and parking use them)
    lane_length     (L,) arc length of each lane (m)
    lane_turn       (L,) ntt.vocabulary.STRAIGHT (road lane or straight connector), LEFT or RIGHT
    speed_limit     (L,) m/s: a road lane its road's, a connector the lower of its two lanes'
    conflict        (L, L) bool, connector lanes that must not be used at the same time
    clear           (L, L) arc length along lane i after which a vehicle on i no longer blocks
                    a conflicting lane j (m)
    passage_*       (L, 2) crossings a lane runs over: crossing id (pad: num_crossings) and the
                    arc-length interval [s0, s1] on the lane (m)
    """

    map: MapData
    network: RoadNetwork
    roads: Roads
    lane_length: np.ndarray
    lane_turn: np.ndarray
    speed_limit: np.ndarray
    conflict: np.ndarray
    clear: np.ndarray
    passage_crossing: np.ndarray
    passage_s0: np.ndarray
    passage_s1: np.ndarray

    @property
    def num_crossings(self) -> int:
        return len(self.map.crossings)


def _lane_passages(roads: Roads, n_lanes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    cid = np.full((n_lanes, PASSAGES_PER_LANE), len(roads.crossings), dtype=np.int64)
    s0 = np.zeros((n_lanes, PASSAGES_PER_LANE))
    s1 = np.zeros((n_lanes, PASSAGES_PER_LANE))
    used = np.zeros(n_lanes, dtype=np.int64)
    for lane, c, a, b in zip(
        roads.passage_lane, roads.passage_crossing, roads.passage_s0, roads.passage_s1, strict=True
    ):
        cid[lane, used[lane]], s0[lane, used[lane]], s1[lane, used[lane]] = c, a, b
        used[lane] += 1
    return cid, s0, s1


def build_town(rng: np.random.Generator, style: TownStyle) -> Town:
    """A town drawn from ``style`` with ``rng`` (the only source of randomness)."""
    net = build_network(rng, style)
    roads = build_roads(net, style.crossing_width)
    n_road = len(roads.lanes)
    polygons, corners, conn = build_junctions(net, roads, roads.lanes)
    n_conn = len(conn.src)
    n_lanes = n_road + n_conn
    lanes = roads.lanes + list(conn.polylines)
    successors: list[list[int]] = [[] for _ in range(n_lanes)]
    for c, (a, b) in enumerate(zip(conn.src, conn.dst, strict=True)):
        successors[int(a)].append(n_road + c)
        successors[n_road + c].append(int(b))
    lane_width = np.concatenate([roads.lane_width, np.asarray(roads.lane_width)[conn.src]])
    pad = -np.ones(n_conn, dtype=np.int64)
    m = MapData(
        lanes=lanes,
        lane_width=lane_width,
        lane_successors=successors,
        lane_left=np.concatenate([np.asarray(roads.lane_left, dtype=np.int64), pad]),
        lane_right=np.concatenate([np.asarray(roads.lane_right, dtype=np.int64), pad]),
        lane_road=np.concatenate([np.asarray(roads.lane_road, dtype=np.int64), len(net.edges) + conn.node]),
        lane_is_connector=np.arange(n_lanes) >= n_road,
        dividers=roads.dividers,
        divider_solid=np.asarray(roads.divider_solid, dtype=bool),
        boundaries=roads.boundaries + corners,
        crossings=roads.crossings,
        drivable=roads.drivable + polygons,
    )
    conn_len = np.linalg.norm(np.diff(conn.polylines, axis=1), axis=2).sum(1)
    conflict = np.zeros((n_lanes, n_lanes), dtype=bool)
    conflict[n_road:, n_road:] = conn.conflict
    clear = np.zeros((n_lanes, n_lanes))
    clear[n_road:, n_road:] = conn.clear
    cid, s0, s1 = _lane_passages(roads, n_lanes)
    road_limit = net.speed_limit[np.asarray(roads.lane_road, dtype=np.int64)]
    conn_limit = np.minimum(road_limit[conn.src], road_limit[conn.dst])
    return Town(
        map=m,
        network=net,
        roads=roads,
        lane_length=np.concatenate([roads.lane_length, conn_len]),
        lane_turn=np.concatenate([np.full(n_road, STRAIGHT, dtype=np.int64), conn.turn]),
        speed_limit=np.concatenate([road_limit, conn_limit]),
        conflict=conflict,
        clear=clear,
        passage_crossing=cid,
        passage_s0=s0,
        passage_s1=s1,
    )
