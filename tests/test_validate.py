"""validate_scenario: every invariant broken once, and the two documented fallbacks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ntt.geometry import arc_length
from ntt.scenario.errors import DataError
from ntt.scenario.schema import EgoTrack, MapData, Route, Scenario, Tracks
from ntt.scenario.validate import validate_scenario


def make_scenario(steps: int = 61, speed: float = 10.0, agents: int = 2) -> Scenario:
    """A straight road along x; the ego drives it at ``speed`` m/s; agents follow 10 m behind."""
    t = np.arange(steps) * 0.1
    ego_xy = np.stack([speed * t, np.zeros(steps)], 1)
    lanes = [np.array([[-20.0, 0.0], [40.0, 0.0]]), np.array([[40.0, 0.0], [100.0, 0.0]])]
    xy = np.repeat(ego_xy[None] - [10.0, 0.0], agents, axis=0) + np.arange(agents)[:, None, None]
    return Scenario(
        scenario_id="toy",
        source="test",
        dt=0.1,
        map=MapData(
            lanes=lanes,
            lane_width=np.array([3.5, 3.5]),
            lane_successors=[[1], []],
            lane_left=np.array([-1, -1]),
            lane_right=np.array([-1, -1]),
            lane_road=np.array([0, 1]),
            lane_is_connector=np.array([False, False]),
            dividers=[np.array([[-20.0, 1.75], [100.0, 1.75]])],
            divider_solid=np.array([True]),
            boundaries=[np.array([[-20.0, -1.75], [100.0, -1.75]])],
            crossings=[],
            drivable=[np.array([[-20.0, -1.75], [100.0, -1.75], [100.0, 1.75], [-20.0, 1.75]])],
        ),
        agents=Tracks(
            xy=xy,
            yaw=np.zeros((agents, steps)),
            vel=np.tile([speed, 0.0], (agents, steps, 1)),
            length=np.full(agents, 4.5),
            width=np.full(agents, 1.9),
            cls=np.zeros(agents, dtype=np.int64),
            valid=np.ones((agents, steps), dtype=bool),
            ids=[f"a{k}" for k in range(agents)],
        ),
        ego=EgoTrack(xy=ego_xy, yaw=np.zeros(steps), vel=np.tile([speed, 0.0], (steps, 1))),
        route=Route(lanes=[0, 1], polyline=ego_xy[::10].copy()),
        meta={"file": "toy.pkl"},
    )


def test_valid_scenario_passes_unchanged():
    scn = make_scenario()
    out = validate_scenario(scn)
    np.testing.assert_array_equal(out.route.polyline, scn.route.polyline)
    np.testing.assert_array_equal(out.agents.xy, scn.agents.xy)
    assert out.meta["agent_steps_invalidated"] == 0 and out.meta["route_extended_m"] == 0.0


def test_a_measured_ego_status_passes_unchanged():
    scn = replace_ego(make_scenario(), status=np.tile([10.0, 0.0, 0.0], (61, 1)))
    np.testing.assert_array_equal(validate_scenario(scn).ego.status, scn.ego.status)


def replace_map(scn: Scenario, **kw) -> Scenario:
    return dataclasses.replace(scn, map=dataclasses.replace(scn.map, **kw))


def replace_agents(scn: Scenario, **kw) -> Scenario:
    return dataclasses.replace(scn, agents=dataclasses.replace(scn.agents, **kw))


def replace_ego(scn: Scenario, **kw) -> Scenario:
    return dataclasses.replace(scn, ego=dataclasses.replace(scn.ego, **kw))


def replace_route(scn: Scenario, route: Route) -> Scenario:
    return dataclasses.replace(scn, route=route)


def nan_at(a: np.ndarray, index: tuple, value: float = np.nan) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a[index] = value
    return a


BROKEN = {
    "dt zero": (lambda s: dataclasses.replace(s, dt=0.0), "dt must be"),
    "dt nan": (lambda s: dataclasses.replace(s, dt=float("nan")), "dt must be"),
    "ego yaw nan": (lambda s: replace_ego(s, yaw=nan_at(s.ego.yaw, (3,))), "ego.yaw"),
    "ego vel inf": (lambda s: replace_ego(s, vel=s.ego.vel + np.inf), "ego.vel"),
    "ego yaw shape": (lambda s: replace_ego(s, yaw=s.ego.yaw[:-1]), "ego.yaw has shape"),
    "ego size": (lambda s: replace_ego(s, width=0.0), "ego size"),
    "ego status shape": (
        lambda s: replace_ego(s, status=np.zeros((s.num_steps, 2))),
        r"ego.status has shape \(61, 2\), expected \(61, 3\)",
    ),
    "ego status nan": (
        lambda s: replace_ego(s, status=nan_at(np.zeros((s.num_steps, 3)), (4, 2))),
        "ego.status has 1 non-finite",
    ),
    "no lanes": (lambda s: replace_map(s, lanes=[]), "no lanes"),
    "1-point lane": (lambda s: replace_map(s, lanes=[s.map.lanes[0][:1], s.map.lanes[1]]), r"lane\[0\]"),
    "nan lane": (lambda s: replace_map(s, lanes=[nan_at(s.map.lanes[0], (1, 0)), s.map.lanes[1]]), "lane"),
    "successor range": (lambda s: replace_map(s, lane_successors=[[2], []]), "lane_successors"),
    "successor count": (lambda s: replace_map(s, lane_successors=[[1]]), "lane_successors"),
    "left range": (lambda s: replace_map(s, lane_left=np.array([-2, -1])), "lane_left"),
    "width shape": (lambda s: replace_map(s, lane_width=np.array([3.5])), "lane_width"),
    "width zero": (lambda s: replace_map(s, lane_width=np.array([3.5, 0.0])), "lane_width"),
    "divider_solid": (lambda s: replace_map(s, divider_solid=np.array([True, False])), "divider_solid"),
    "nan boundary": (lambda s: replace_map(s, boundaries=[nan_at(s.map.boundaries[0], (0, 1))]), "boundary"),
    "agent xy shape": (lambda s: replace_agents(s, xy=s.agents.xy[:, :-1]), "agents.xy"),
    "agent valid shape": (lambda s: replace_agents(s, valid=s.agents.valid[:1]), "agents.valid"),
    "agent cls": (lambda s: replace_agents(s, cls=np.array([0, 4])), "agents.cls"),
    "agent length": (lambda s: replace_agents(s, length=np.array([4.5, -1.0])), "agents.length"),
    "agent ids": (lambda s: replace_agents(s, ids=["x"]), "agents.ids"),
    "route nan": (
        lambda s: dataclasses.replace(s, route=Route([0], nan_at(s.route.polyline, (2, 0)))),
        "route",
    ),
    "route lanes": (lambda s: replace_route(s, Route([5], s.route.polyline)), "route.lanes"),
    "short": (lambda s: make_scenario(steps=50), "shorter than 5.0 s"),
    "ego jump": (
        lambda s: replace_ego(s, xy=nan_at(s.ego.xy, (30, 0), 1e9)),
        "ego jumps 1e[+]?09 m between steps 29",
    ),
    "ego off the map": (
        lambda s: replace_ego(s, xy=s.ego.xy + [0.0, 1e9]),
        "1e[+]?09 m from the nearest lane",
    ),
    "absurd map": (
        lambda s: replace_map(s, dividers=[np.array([[0.0, 1.75], [1e9, 1.75]])]),
        "map polylines",
    ),
    "agents all nan": (lambda s: replace_agents(s, xy=s.agents.xy * np.nan), "all 2 agents are non-finite"),
    "route absurd": (
        lambda s: replace_route(s, Route([0], np.array([[0.0, 0.0], [1e9, 0.0]]))),
        "route is 1e",
    ),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_each_broken_invariant_raises_naming_file_and_scene(name):
    breaker, pattern = BROKEN[name]
    with pytest.raises(DataError, match=pattern) as info:
        validate_scenario(breaker(make_scenario()))
    assert str(info.value).startswith("toy.pkl [scene toy]: ")


def test_exactly_min_duration_passes_and_file_argument_wins():
    validate_scenario(make_scenario(steps=51))
    with pytest.raises(DataError, match=r"^other\.pkl \[scene toy\]"):
        validate_scenario(make_scenario(steps=51), file="other.pkl", min_duration_s=6.0)


def test_nonfinite_agent_values_fallback():
    scn = make_scenario()
    valid = scn.agents.valid.copy()
    valid[1, 40:] = False
    xy = nan_at(scn.agents.xy, (0, 5, 0))  # valid step of agent 0
    xy[1, 50, 1] = np.inf  # already invalid step of agent 1
    yaw = nan_at(scn.agents.yaw, (0, 7))  # another valid step of agent 0
    broken = replace_agents(scn, xy=xy, yaw=yaw, valid=valid)
    out = validate_scenario(broken)
    assert out.meta["agent_steps_invalidated"] == 2
    expected = valid.copy()
    expected[0, [5, 7]] = False
    np.testing.assert_array_equal(out.agents.valid, expected)
    assert np.isfinite(out.agents.xy).all() and np.isfinite(out.agents.yaw).all()
    np.testing.assert_array_equal(out.agents.xy[expected], scn.agents.xy[expected])
    assert np.isnan(broken.agents.xy[0, 5, 0])  # the input is not modified
    again = validate_scenario(out)
    assert again.meta["agent_steps_invalidated"] == 2


def test_short_route_is_extended_along_the_lane_graph():
    scn = make_scenario()
    route = Route(lanes=[0], polyline=np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [20.0, 0.0]]))
    out = validate_scenario(dataclasses.replace(scn, route=route))
    # 20 m long, ends on lane 0 (to x = 40): 20 m more along it, then 10 m on its successor 1
    np.testing.assert_allclose(out.route.polyline[-1], [50.0, 0.0])
    np.testing.assert_array_equal(out.route.polyline[: len(route.polyline)], route.polyline)
    np.testing.assert_allclose(out.route.polyline[:, 1], 0.0)  # on the lanes
    assert arc_length(out.route.polyline)[-1] == pytest.approx(50.0)
    assert out.meta["route_extended_m"] == pytest.approx(30.0)
    assert out.route.lanes == [0, 1]
    again = validate_scenario(out)
    np.testing.assert_array_equal(again.route.polyline, out.route.polyline)
    assert again.meta["route_extended_m"] == pytest.approx(30.0)


def test_route_extension_stops_where_the_lane_graph_ends():
    scn = make_scenario()
    dead_end = Route(lanes=[1], polyline=np.array([[70.0, 0.0], [90.0, 0.0]]))
    out = validate_scenario(dataclasses.replace(scn, route=dead_end))
    np.testing.assert_allclose(out.route.polyline[-1], [100.0, 0.0])  # lane 1 has no successor
    assert out.meta["route_extended_m"] == pytest.approx(10.0)
    again = validate_scenario(out)
    np.testing.assert_array_equal(again.route.polyline, out.route.polyline)
    # a route ending off every lane (heading +y, 10 m beside lane 0) is not extrapolated off the map
    off = Route(lanes=[0], polyline=np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    out = validate_scenario(dataclasses.replace(scn, route=off))
    np.testing.assert_array_equal(out.route.polyline, off.polyline)
    assert out.meta["route_extended_m"] == 0.0


def test_waiting_ego_is_valid_and_its_route_follows_its_lane():
    scn = make_scenario(speed=0.0)  # waits at x = 0 the whole scene
    scn = replace_route(scn, Route(lanes=[0], polyline=scn.ego.xy[:1].copy()))
    out = validate_scenario(scn)
    np.testing.assert_allclose(out.route.polyline[[0, -1]], [[0.0, 0.0], [50.0, 0.0]])
    assert out.route.lanes == [0, 1] and out.meta["route_extended_m"] == pytest.approx(50.0)
    # with no lane listed, the lane is found by position and the ego's heading
    out = validate_scenario(replace_route(scn, Route(lanes=[], polyline=scn.ego.xy[:1].copy())))
    assert out.route.lanes == [0, 1]
    # a waiting ego on no lane has no route at all
    off = replace_route(scn, Route(lanes=[], polyline=np.array([[0.0, 20.0]])))
    with pytest.raises(DataError, match="fewer than 2 distinct points and no lane"):
        validate_scenario(replace_ego(off, xy=off.ego.xy + [0.0, 20.0]))


def test_agent_nonfinite_at_every_valid_step_is_dropped_and_counted():
    scn = make_scenario(agents=3)
    xy = scn.agents.xy.copy()
    xy[1] = np.nan
    out = validate_scenario(replace_agents(scn, xy=xy))
    assert out.agents.ids == ["a0", "a2"] and out.agents.num_agents == 2
    assert out.meta["agents_dropped_nonfinite"] == 1 and out.meta["agent_steps_invalidated"] == 0
    np.testing.assert_array_equal(out.agents.xy, scn.agents.xy[[0, 2]])
    assert validate_scenario(out).meta["agents_dropped_nonfinite"] == 1


def test_degenerate_route_raises():
    scn = make_scenario()
    route = Route(lanes=[], polyline=np.array([[3.0, 40.0], [3.0, 40.0]]))  # beside every lane
    with pytest.raises(DataError, match="fewer than 2 distinct points"):
        validate_scenario(dataclasses.replace(scn, route=route))
