"""Lane-graph inference from geometry: hand-built maps with known answers, and a slow reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ntt.scenario.lane_graph import LaneGraph, LaneGraphConfig, densify, infer_lane_graph, match_lanes


def line(x0: float, y0: float, x1: float, y1: float, n: int = 11) -> np.ndarray:
    return np.stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)], axis=1)


def ray(x0: float, y0: float, heading_deg: float, length: float) -> np.ndarray:
    h = math.radians(heading_deg)
    return line(x0, y0, x0 + length * math.cos(h), y0 + length * math.sin(h))


def slow_successors(lanes: list[np.ndarray], gap: float, tol_deg: float) -> list[list[int]]:
    """The successor rule written as a plain double loop."""

    def heading(a: np.ndarray, b: np.ndarray) -> float:
        return math.atan2(b[1] - a[1], b[0] - a[0])

    out = []
    for i, li in enumerate(lanes):
        succ = []
        for j, lj in enumerate(lanes):
            if i == j or math.dist(li[-1], lj[0]) > gap:
                continue
            d = heading(lj[0], lj[1]) - heading(li[-2], li[-1])
            if abs(math.atan2(math.sin(d), math.cos(d))) <= math.radians(tol_deg):
                succ.append(j)
        out.append(succ)
    return out


def test_successors_hand_built():
    lanes = [
        line(0, 0, 10, 0),  # 0
        line(10, 0, 20, 0),  # 1: continues 0
        ray(10, 0, 60, 10),  # 2: starts at the end of 0 but turns 60 deg at once
        line(11, 0.5, 20, 0.5),  # 3: gap 1.12 m, aligned: continues 0
        line(11.6, 0, 20, 0),  # 4: gap 1.6 m: too far
        line(10, 0, 0, 0),  # 5: 0 reversed, its end meets 0's start head-on
    ]
    graph = infer_lane_graph(lanes)
    assert graph.successors == [[1, 3], [], [], [], [], []]


def test_successor_heading_tolerance_is_the_configured_one():
    lanes = [line(0, 0, 10, 0), ray(10, 0, 25, 10)]
    assert infer_lane_graph(lanes).successors == [[1], []]
    assert infer_lane_graph(lanes, cfg=LaneGraphConfig(heading_tol_deg=20)).successors == [[], []]


def test_neighbours_and_roads_hand_built():
    lanes = [
        line(0, 0, 30, 0),  # 0
        line(0, 3.5, 30, 3.5),  # 1: left of 0
        line(0, -3.0, 30, -3.0),  # 2: right of 0
        line(0, 7.0, 30, 7.0),  # 3: left of 1, 7 m from 0
        line(30, -6.5, 0, -6.5),  # 4: other direction, 3.5 m right of 2: same road, no neighbour
        line(0, 30, 30, 30),  # 5: another road
        line(0, -12, 30, -12),  # 6: 5.5 m beyond 4 (too far, and other direction): another road
    ]
    graph = infer_lane_graph(lanes)
    assert graph.left.tolist() == [1, 3, 0, -1, -1, -1, -1]
    assert graph.right.tolist() == [2, 0, -1, 1, -1, -1, -1]
    road = graph.road
    assert len(set(road[:5].tolist())) == 1
    assert len({road[0], road[5], road[6]}) == 3


def test_connectors_are_never_neighbours_of_lanes_and_branches_share_a_road():
    lanes = [
        line(0, 0, 10, 0),  # 0: approach lane
        line(10, 0, 30, 0),  # 1: connector straight on
        ray(10, 0, -20, 20),  # 2: connector bearing right, shares its start with 1
        line(0, 3.5, 30, 3.5),  # 3: ordinary lane beside connector 1
    ]
    graph = infer_lane_graph(lanes, is_connector=np.array([False, True, True, False]))
    assert graph.left[1] == -1 and graph.right[3] == -1
    assert graph.road[1] == graph.road[2] != graph.road[0]
    assert graph.successors[0] == [1, 2]


def test_successors_match_slow_reference_on_random_lanes():
    rng = np.random.default_rng(0)
    lanes = []
    for _ in range(80):
        start = rng.uniform(0, 40, 2)
        lanes.append(ray(start[0], start[1], rng.uniform(-180, 180), rng.uniform(2, 10)))
    # chain some lanes so that successors exist, with jittered joints
    for k in range(0, 60, 2):
        end = lanes[k][-1] + rng.normal(0, 0.8, 2)
        lanes[k + 1] = ray(end[0], end[1], math.degrees(math.atan2(*(lanes[k][-1] - lanes[k][-2])[::-1])), 5)
    cfg = LaneGraphConfig()
    fast = infer_lane_graph(lanes, cfg=cfg).successors
    assert fast == slow_successors(lanes, cfg.successor_gap_m, cfg.heading_tol_deg)
    assert sum(map(len, fast)) >= 20


def test_bad_arguments():
    with pytest.raises(ValueError, match="at least 2 points"):
        infer_lane_graph([np.zeros((1, 2))])
    with pytest.raises(ValueError, match="is_connector"):
        infer_lane_graph([line(0, 0, 1, 0)], is_connector=np.zeros(2, bool))
    with pytest.raises(ValueError, match="spacing"):
        densify([line(0, 0, 1, 0)], 0.0)
    empty = infer_lane_graph([])
    assert empty.successors == [] and empty.road.shape == (0,)


def _graph_and_points(lanes: list[np.ndarray]) -> tuple[LaneGraph, object]:
    return infer_lane_graph(lanes), densify(lanes, 0.5)


def test_match_lanes_stays_on_one_branch_where_branches_overlap():
    approach = line(0, 0, 10, 0)
    straight = line(10, 0, 30, 0)
    # a branch that first overlaps the straight lane exactly, then bears left
    bend = np.concatenate([line(10, 0, 16, 0, 7), ray(16, 0, 25, 12)[1:]])
    lanes = [approach, bend, straight]
    graph, points = _graph_and_points(lanes)
    assert graph.successors[0] == [1, 2]
    xs = np.arange(0.0, 29.0, 0.5)
    path = np.stack([xs, np.zeros_like(xs)], 1)
    got = match_lanes(points, graph, path, np.zeros(len(xs)))
    assert got[xs < 9.5].tolist() == [0] * int((xs < 9.5).sum())
    assert (got[xs > 10.5] == 2).all()  # never the bend, though it is as near for 6 m


def test_match_lanes_uses_heading_and_radius():
    lanes = [line(0, 0, 20, 0), line(20, 3.5, 0, 3.5)]
    graph, points = _graph_and_points(lanes)
    xy = np.array([[5.0, 1.5], [5.0, 1.5], [5.0, 20.0]])
    yaw = np.array([0.0, math.pi, 0.0])
    # nearest lane is 0 for the first pose; heading west selects lane 1; 20 m away: none
    assert match_lanes(points, graph, xy, yaw).tolist() == [0, 1, -1]
    with pytest.raises(ValueError, match="expected xy"):
        match_lanes(points, graph, xy, yaw[:2])
