"""Decision samples on hand-built junctions (tests/junctions.py): the label, the exits, the
counterfactual paths; and the route junctions of the lane graph."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from junctions import (
    ENTRY_S,
    LANE_BACK,
    LANE_IN,
    LEFT,
    NORTH,
    RIGHT,
    ROADS,
    SOUTH,
    STRAIGHT,
    junction_map,
    junction_scenario,
    turning_ego_path,
)
from synthetic import straight_road_scenario

from ntt.data.dataset import collate_samples
from ntt.metrics.suite import EvalSuite
from ntt.sample.builder import build_samples
from ntt.sample.config import DecisionConfig, SampleConfig
from ntt.sample.decision import route_positions
from ntt.scenario.route_junctions import route_junctions, same_direction_lanes
from ntt.scenario.schema import Route

# ego at 8 m/s from x = -100: route arc 100 + 8 t, the entry 190 m: d = 90 - 8 t; reach 8 * 3 - 5 = 19 m,
# so 0 < d <= 19 for t in [8.875, 11.25): the key frames at 9.0 .. 11.0 s
DECISION_STEPS = [90, 95, 100, 105, 110]


def decision_steps(samples: list[dict]) -> list[int]:
    return [int(s["meta"][1]) for s in samples if s["decision"]]


def at_step(samples: list[dict], step: int) -> dict:
    return next(s for s in samples if int(s["meta"][1]) == step)


def test_four_way_junction_label_and_exits():
    samples = build_samples(junction_scenario(NORTH), SampleConfig())
    assert decision_steps(samples) == DECISION_STEPS  # too far before 90, inside the junction after 110
    s = at_step(samples, 100)  # ego at (-20, -1.75), heading east: the entry 10 m ahead
    assert s["exit_nav"].shape == (3, 11, 2) and s["exit_nav"].dtype == np.float32
    np.testing.assert_array_equal(s["exit_nav"][0], s["nav_path"])
    # exits: the route's (north, a left turn) first, then east (road 1), south (road 3); no U-turn
    np.testing.assert_array_equal(s["exit_lane_exit"], [0, 1, 2])
    assert s["exit_lanes"].shape == (3, 20, 2)
    ends = [
        [[10.0, 0.0], [20.0 + 1.75, 40.0 + 1.75]],  # left: connector, then 30 m up the north arm
        [[10.0, 0.0], [60.0, 0.0]],  # straight: 20 m connector + 30 m east
        [[10.0, 0.0], [20.0 - 1.75, -40.0 + 1.75]],  # right
    ]
    np.testing.assert_allclose(s["exit_lanes"][:, [0, -1]], ends, atol=1e-4)
    # the left lane's first points (2.55 m apart, on the connector's chords) on its quarter circle
    left = s["exit_lanes"][0, :7].astype(np.float64)
    np.testing.assert_allclose(np.hypot(left[:, 0] - 10.0, left[:, 1] - 11.75), 11.75, atol=0.02)
    for other in at_step(samples, 85), at_step(samples, 115):
        assert other["exit_nav"].shape == (0, 11, 2) and other["exit_lanes"].shape == (0, 20, 2)
        assert other["exit_lane_exit"].shape == (0,)


def test_t_junction_has_two_exits_the_routes_first():
    samples = build_samples(junction_scenario(SOUTH, east_arm=False), SampleConfig())
    assert decision_steps(samples) == DECISION_STEPS
    s = at_step(samples, 100)
    assert s["exit_nav"].shape == (2, 11, 2)
    np.testing.assert_array_equal(s["exit_lane_exit"], [0, 1])
    np.testing.assert_allclose(s["exit_lanes"][:, -1], [[18.25, -38.25], [21.75, 41.75]], atol=1e-4)


def test_no_junction_no_decision():
    samples = build_samples(straight_road_scenario(num_agents=0), SampleConfig())
    assert samples and not decision_steps(samples)
    assert all(s["exit_nav"].shape == (0, 11, 2) for s in samples)


def test_an_ego_already_turning_is_not_a_decision_sample():
    # it leaves lane 0 at x = -25 (t = 9.375 s) on a 15 m arc: at t0 = 10.0 s it has turned
    # 5 / 15 rad = 19 deg over its history, at 10.5 s 9 / 15 rad = 34 deg > 30 deg
    samples = build_samples(junction_scenario(NORTH, ego_path=turning_ego_path()), SampleConfig())
    assert decision_steps(samples) == [90, 95, 100]
    # at 60 deg the frames up to 11.5 s pass: the history of 11.5 s (from 10 s on, 5 .. 17 m into the
    # arc) turned by 12 / 15 rad = 46 deg, and the ego still projects before the entry (x = -11.4)
    loose = SampleConfig(decision=DecisionConfig(max_history_turn_deg=60.0))
    turning = build_samples(junction_scenario(NORTH, ego_path=turning_ego_path()), loose)
    assert decision_steps(turning) == [90, 95, 100, 105, 110, 115]


def test_a_junction_too_far_is_not_a_decision_sample():
    # standing 20 m before the entry: reach = max(0, 2 m/s) * 3 s - 5 m = 1 m
    assert not decision_steps(build_samples(junction_scenario(start_x=-30.0, speed=0.0), SampleConfig()))
    # creeping at 3 m/s from 31.2 m before the entry: reach 4 m, d = 31.2 - 3 t: t in [9.07, 10.4)
    samples = build_samples(junction_scenario(start_x=-41.2, speed=3.0), SampleConfig())
    assert decision_steps(samples) == [95, 100]


def test_counterfactual_paths_share_the_path_up_to_the_junction():
    samples = build_samples(junction_scenario(NORTH), SampleConfig(), scenario_index=3, seed=1)
    for step in DECISION_STEPS:
        s = at_step(samples, step)
        assert np.abs(s["nav_error"][:2]).max() > 0.1  # the noise is on
        ego_x = -100.0 + 8.0 * step / 10  # ego at (ego_x, -1.75) heading east: global x = ego x + x
        shift = abs(float(s["nav_error"][1]))  # the noisy path is moved this far along x
        before = s["nav_path"][:, 0] + ego_x < -10.0 - 1.0 - shift  # >= 1 m before the entry
        assert before.sum() >= (1 if ego_x < -16.0 else 0)
        for path in s["exit_nav"][1:]:
            np.testing.assert_array_equal(path[before], s["nav_path"][before])
            assert np.linalg.norm(path[-1] - s["nav_path"][-1]) > 10.0  # another exit at the end
    # the exits' paths end on their roads' centres: east (y = 0 globally), south (x = 0)
    s = at_step(samples, 90)
    bias = abs(float(s["nav_error"][0])) + 3 * 0.5 + 1.0  # lateral bias, jitter, simplification
    assert abs(s["exit_nav"][1, -1, 1] - 1.75) < bias and abs(s["exit_nav"][2, -1, 0] - 28.0) < bias


def test_route_junctions_of_the_four_way_junction():
    m = junction_map()
    route = Route(
        [LANE_IN, LEFT, NORTH], np.concatenate([m.lanes[LANE_IN], m.lanes[LEFT][1:], m.lanes[NORTH][1:]])
    )
    (jn,) = route_junctions(route, m)
    assert jn.entry_s == pytest.approx(ENTRY_S)
    assert jn.exit_s == pytest.approx(ENTRY_S + 11.75 * np.pi / 2, abs=0.05)  # the polyline's quarter circle
    np.testing.assert_allclose(jn.entry_xy, [-10.0, -1.75])
    assert jn.approach == [LANE_IN]
    assert [ex.road for ex in jn.exits] == [ROADS[NORTH], ROADS[2], ROADS[SOUTH]]
    assert [[(mv.source, mv.connectors, mv.exit_lane) for mv in ex.movements] for ex in jn.exits] == [
        [(LANE_IN, [LEFT], NORTH)],
        [(LANE_IN, [STRAIGHT], 2)],
        [(LANE_IN, [RIGHT], SOUTH)],
    ]
    # a lane route whose exit no movement reaches: no exits; a run at the route's end: no junction
    assert route_junctions(Route([LANE_IN, LEFT, LANE_BACK], route.polyline), m)[0].exits == []
    assert route_junctions(Route([LANE_IN, LEFT], route.polyline), m) == []
    # a route that does not pass the connector's start (lanes of another drive): no junction
    far = Route(route.lanes, route.polyline + [0.0, 50.0])
    assert route_junctions(far, m) == []


def test_movements_from_every_lane_of_the_approach_road():
    m = junction_map()
    # a second eastbound lane (12, the outer one) right of lane 0 with only the right turn from it
    m.lanes.append(np.array([[-200.0, -5.25], [-10.0, -5.25]]))
    m.lanes.append(np.array([[-10.0, -5.25], [-6.0, -6.0], [-5.25, -10.0]]))  # 13: connector 12 -> 6
    m.lane_successors[0] = [STRAIGHT, LEFT]  # the inner lane: straight and left only
    m.lane_successors += [[13], [6]]
    m.lane_width = np.full(14, 3.5)
    m.lane_left, m.lane_right = np.append(m.lane_left, [0, -1]), np.append(m.lane_right, [-1, -1])
    m.lane_right[0] = 12
    m.lane_road = np.append(m.lane_road, [0, 4])
    m.lane_is_connector = np.append(m.lane_is_connector, [False, True])
    assert same_direction_lanes(m, 0) == [0, 12] and same_direction_lanes(m, 12) == [12, 0]
    route = Route([0, LEFT, NORTH], np.concatenate([m.lanes[0], m.lanes[LEFT][1:], m.lanes[NORTH][1:]]))
    (jn,) = route_junctions(route, m)
    assert [ex.road for ex in jn.exits] == [2, 1, 3]
    assert [(mv.source, mv.connectors) for mv in jn.exits[2].movements] == [(12, [13])]
    # the route is on the outer lane turning right: the left turn is still legal (the inner lane's)
    route = Route([12, 13, 6], np.concatenate([m.lanes[12], m.lanes[13][1:], m.lanes[6][1:]]))
    (jn,) = route_junctions(route, m)
    assert [ex.road for ex in jn.exits] == [3, 1, 2] and jn.approach == [12, 0]


def test_route_positions_follow_the_heading():
    # a route out along y = 0 and back along y = 1: the pose heading back projects onto the way back
    poly = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 1.0], [0.0, 1.0]])
    s = route_positions(poly, np.array([[30.0, 0.4], [30.0, 0.4]]), np.array([0.0, np.pi]))
    np.testing.assert_allclose(s, [30.0, 171.0])


def test_exit_match_on_the_decision_samples_of_the_junction():
    samples = [s for s in build_samples(junction_scenario(NORTH), SampleConfig()) if s["decision"]]
    b = collate_samples(samples)
    assert b["exit_mask"].tolist() == [[True] * 3] * 5 and b["exit_lane_mask"].shape == (5, 3)
    straight_on = torch.zeros(5, 6, 2)
    straight_on[..., 0] = torch.arange(1, 7) * 4.0  # 8 m/s straight ahead: into the straight exit
    for plan, match in ((b["ego_future"][..., :2], 100.0), (straight_on, 0.0)):
        suite = EvalSuite(perception=False, subsets=("all", "decision"))
        suite.update({"plan": plan}, b)
        out = suite.compute()
        assert out["decision/exit_match"] == match and out["decision/exit_none"] == 0.0
        assert out["decision/n"] == 5 and "decision/exit_swap_follow" not in out
