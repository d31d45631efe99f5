"""The navigation path: 5 m spacing, nearest start point, road centre, noise, and no future leak."""

import dataclasses

import numpy as np
import pytest
from synthetic import straight_road_scenario, turn_scenario

from ntt.frames import from_ego
from ntt.sample.builder import ScenarioContext, build_samples
from ntt.sample.config import NavConfig, SampleConfig
from ntt.sample.navigation import build_navigation_route, nav_path, reroute, smooth_noise
from ntt.scenario.errors import DataError
from ntt.scenario.schema import Route


def cfg(**nav) -> SampleConfig:
    return SampleConfig(nav=NavConfig(**nav))


EXACT = cfg(noise=False, road_centre=False)


def test_exact_route_is_the_ego_lane_at_5m_spacing():
    samples = build_samples(straight_road_scenario(), EXACT)
    for s in samples:
        p = s["nav_path"]
        assert p.shape == (11, 2) and p.dtype == np.float32
        np.testing.assert_allclose(np.diff(p[:, 0]), 5.0, atol=1e-4)
        np.testing.assert_allclose(p[:, 1], 0.0, atol=1e-4)  # the route is the ego's lane
        assert -2.5 - 1e-4 <= p[0, 0] <= 2.5 + 1e-4  # nearest 5 m grid point
        np.testing.assert_array_equal(s["nav_error"], 0.0)


def test_start_is_the_route_point_nearest_the_ego_with_noise():
    scn = turn_scenario()
    ctx = ScenarioContext.build(scn, SampleConfig(), 0, 3)
    gaps = np.linalg.norm(np.diff(ctx.nav.points, axis=0), axis=1)
    assert gaps.max() <= 5.0 + 1e-9 and gaps.min() > 4.5  # 5 m along a smooth, slightly bent arc
    for s in build_samples(scn, SampleConfig(), seed=3):
        t0 = s["meta"][1]
        o, yaw = scn.ego.xy[t0], scn.ego.yaw[t0]
        start = from_ego(s["nav_path"][0].astype(float), o, yaw)
        nearest = ctx.nav.points[np.argmin(np.linalg.norm(ctx.nav.points - o, axis=1))]
        np.testing.assert_allclose(start, nearest, atol=1e-3)


def test_path_ignores_the_ego_future():
    scn = turn_scenario()
    base = build_samples(scn, SampleConfig(), seed=1)
    cut = 100  # swerve the ego after step 100
    scn.ego.xy[cut + 1 :] += np.array([0.0, 25.0]) + np.linspace(0, 30, len(scn.ego.xy) - cut - 1)[:, None]
    changed = build_samples(scn, SampleConfig(), seed=1)
    before = [(a, b) for a, b in zip(base, changed, strict=True) if a["meta"][1] <= cut]
    assert len(before) > 10
    for a, b in before:
        np.testing.assert_array_equal(a["nav_path"], b["nav_path"])
        np.testing.assert_array_equal(a["nav_error"], b["nav_error"])
    assert any(not np.array_equal(a["ego_future"], b["ego_future"]) for a, b in before)


def test_straight_route_while_the_ego_turns_gives_a_straight_path():
    left = [s for s in build_samples(turn_scenario(route_turns=False), EXACT) if s["command"] == 1]
    assert left  # the ego does turn left ...
    for s in left:
        yaw = np.arctan2(*np.diff(s["nav_path"], axis=0)[:, ::-1].T)
        assert np.ptp(yaw) < 1e-3  # ... but the path is one straight line along the route
    turning = [s for s in build_samples(turn_scenario(route_turns=True), EXACT) if s["command"] == 1]
    assert max(s["nav_path"][-1, 1] for s in turning) > 20  # and it bends where the route does


def test_road_centre_shift_moves_the_route_between_the_two_directions():
    scn = turn_scenario()
    exact = NavConfig(noise=False, simplify_tolerance=0.01)  # Douglas-Peucker may move it < tolerance
    pts = build_navigation_route(scn.route, scn.map, exact, None).points
    on_road0, on_road2 = pts[pts[:, 0] < -15], pts[pts[:, 1] > 15]
    np.testing.assert_allclose(on_road0[:, 1], 0.0, atol=0.01)  # between lanes 0 (y -1.75) and 5 (+1.75)
    np.testing.assert_allclose(on_road2[:, 0], 0.0, atol=0.01)  # between lanes 2 and 6
    raw = build_navigation_route(
        scn.route, scn.map, dataclasses.replace(exact, road_centre=False), None
    ).points
    np.testing.assert_allclose(raw[raw[:, 0] < -15][:, 1], -1.75, atol=0.01)
    no_lanes = Route(lanes=[], polyline=scn.route.polyline)
    raw2 = build_navigation_route(no_lanes, scn.map, exact, None).points
    np.testing.assert_allclose(raw2, raw)


def test_noise_is_per_drive_seeded_and_has_the_configured_size():
    scn = straight_road_scenario()
    a = build_samples(scn, SampleConfig(), seed=5)
    b = build_samples(scn, SampleConfig(), seed=5)
    c = build_samples(scn, SampleConfig(), seed=6)
    assert all(np.array_equal(x["nav_path"], y["nav_path"]) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0]["nav_error"], c[0]["nav_error"])
    assert all(np.array_equal(s["nav_error"], a[0]["nav_error"]) for s in a)  # one draw per drive
    errors = np.array(
        [
            build_navigation_route(scn.route, scn.map, NavConfig(), np.random.default_rng(k)).error
            for k in range(300)
        ]
    )
    assert 0.85 < errors[:, 0].std() < 1.15 and 1.7 < errors[:, 1].std() < 2.3
    assert 0.35 < errors[:, 2].mean() < 0.55


def test_lateral_bias_and_shift_move_the_path_as_drawn():
    scn = straight_road_scenario()
    nav = build_navigation_route(
        scn.route, scn.map, NavConfig(road_centre=False, jitter_std=0.0), np.random.default_rng(2)
    )
    bias, shift, rms = nav.error
    assert rms == 0.0
    np.testing.assert_allclose(nav.points[:, 1], -1.75 + bias, atol=1e-6)  # the route runs east: left = +y
    np.testing.assert_allclose(nav.points[0, 0], -50.0 + shift, atol=1e-6)
    np.testing.assert_allclose(np.diff(nav.points[:, 0]), 5.0, atol=1e-6)
    # a turn: the map offset moves along the drive's initial direction (east), so the route
    # turns `shift` m later and its northbound leg lies `shift` m east of lane 2 (x = 1.75)
    scn = turn_scenario()
    nav = build_navigation_route(
        scn.route,
        scn.map,
        NavConfig(road_centre=False, lateral_std=0.0, jitter_std=0.0, simplify_tolerance=0.01),
        np.random.default_rng(7),
    )
    shift = nav.error[1]
    assert abs(shift) > 0.5
    np.testing.assert_allclose(nav.points[nav.points[:, 1] > 30][:, 0], 1.75 + shift, atol=0.01)


def test_smooth_noise_correlation_length():
    x = smooth_noise(200_000, 1.0, 0.5, 20.0, np.random.default_rng(0))
    assert x.std() == pytest.approx(0.5, rel=0.05)
    lag = 20
    corr = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert corr == pytest.approx(np.exp(-0.5), abs=0.05)


def test_padding_past_the_route_end_continues_the_last_segment():
    scn = straight_road_scenario()
    nav = build_navigation_route(
        Route(lanes=[], polyline=np.array([[0.0, 0.0], [52.0, 0.0]])), scn.map, NavConfig(noise=False), None
    )
    path, k = nav_path(nav, np.array([40.0, 0.0]), 0.0, 10)
    assert k == 8
    np.testing.assert_allclose(path[:, 0], np.arange(11) * 5.0)  # 40 .. 50 on the route, then 55 .. 90
    np.testing.assert_allclose(path[:, 1], 0.0)


def out_and_back():
    """A route out along y = 0 and back along y = 1, and an ego at (21, 0.7): nearer to the way back
    (21, 1) than to the way out (20, 0)."""
    nav = build_navigation_route(
        Route(lanes=[], polyline=np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 1.0], [0.0, 1.0]])),
        None,
        NavConfig(noise=False, simplify_tolerance=0.01),
        None,
    )
    return nav, np.array([21.0, 0.7])


def test_search_continues_forward_from_the_last_match():
    nav, ego = out_and_back()
    _, forward = nav_path(nav, ego, np.pi, 10, start=0, window=8)  # facing the way back, yet ahead
    _, whole = nav_path(nav, ego, np.pi, 10)
    assert nav.points[forward, 1] == pytest.approx(0.0) and nav.points[whole, 1] == pytest.approx(1.0)


def test_a_route_back_along_its_own_road_is_matched_the_way_the_ego_faces():
    """Out along y = 0 and back 1 m beside it: both legs pass the ego; the way it faces decides."""
    nav, ego = out_and_back()
    out, k = nav_path(nav, ego, 0.0, 10)  # heading east: the way out
    assert nav.points[k, 1] == pytest.approx(0.0)
    assert (np.diff(out[:, 0]) > 0).all()  # the path runs ahead of the ego, not behind it
    back, k = nav_path(nav, ego, np.pi, 10)  # heading west: the way back
    assert nav.points[k, 1] == pytest.approx(1.0) and (np.diff(back[:, 0]) > 0).all()
    one_way = build_navigation_route(
        Route(lanes=[], polyline=np.array([[0.0, 0.0], [100.0, 0.0]])), None, NavConfig(noise=False), None
    )
    _, k = nav_path(one_way, np.array([51.0, 0.5]), np.pi, 10)  # no point runs west: the nearest one
    np.testing.assert_allclose(one_way.points[k], [50.0, 0.0])


def test_too_short_route_is_a_data_error():
    scn = straight_road_scenario()
    scn.route = dataclasses.replace(scn.route, lanes=[], polyline=np.array([[0.0, 0.0], [3.0, 0.0]]))
    with pytest.raises(DataError, match=r"synthetic/straight \[scene straight\]: route"):
        build_samples(scn, SampleConfig())


def test_reroute_keeps_the_noise_and_the_points_before_the_splice():
    # a route east along y = 0 for 200 m; rerouted at x = 100 to run north from there
    straight = Route(lanes=[], polyline=np.array([[0.0, 0.0], [200.0, 0.0]]))
    nav = build_navigation_route(straight, None, NavConfig(), np.random.default_rng(5))
    splice = int(np.argmin(np.abs(nav.road[:, 0] - 100.0)))
    np.testing.assert_allclose(nav.road[splice], [100.0, 0.0], atol=0.6)
    north = np.stack([np.full(80, nav.road[splice, 0]), np.arange(1.0, 81.0)], 1)
    other = reroute(nav, splice, north, NavConfig(), np.random.default_rng(5))
    np.testing.assert_array_equal(other.error[:2], nav.error[:2])  # the same bias and shift
    # the noisy path's arc to the point before the splice is >= 99 m: points 0 .. 19 (0 .. 95 m) shared
    np.testing.assert_array_equal(other.points[:20], nav.points[:20])
    assert other.points[-1, 1] > 60.0 and abs(other.points[-1, 0] - 100.0 - nav.error[1]) < 3.0
    # with another noise draw the shared part differs: the generator's state is part of the contract
    third = reroute(nav, splice, north, NavConfig(), np.random.default_rng(6))
    assert not np.array_equal(third.points[:20], nav.points[:20])
    with pytest.raises(ValueError, match="splice"):
        reroute(nav, 0, north, NavConfig(), np.random.default_rng(5))
