"""Expert validity over many seeds of both styles: no collision, on the drivable area, within
the comfort limits, keeps moving, route covers the drive; plus the Scenario contract."""

from __future__ import annotations

import numpy as np
import pytest

from ntt.geometry import arc_length, point_to_polyline
from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario
from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.scenario.validate import validate_scenario
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE

SEEDS = range(20)
CFG = TrafficConfig()
STYLES = {"default": TownStyle.default(), "heldout": TownStyle.heldout()}


def _inside_any(points: np.ndarray, polygons: list[np.ndarray]) -> np.ndarray:
    """(N,) even-odd point-in-polygon test against the union of polygons."""
    inside = np.zeros(len(points), bool)
    x, y = points[:, 0:1], points[:, 1:2]
    for poly in polygons:
        a, b = poly, np.roll(poly, -1, axis=0)
        crosses = (a[:, 1] > y) != (b[:, 1] > y)
        xi = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / np.where(
            b[:, 1] == a[:, 1], 1e-12, b[:, 1] - a[:, 1]
        )
        inside |= ((crosses & (x < xi)).sum(1) % 2) == 1
    return inside


@pytest.fixture(scope="module", params=["default", "heldout"])
def scenarios(request):
    style = TownStyle.default() if request.param == "default" else TownStyle.heldout()
    return [generate_scenario(seed, style, CFG) for seed in SEEDS]


def test_scenario_contract(scenarios):
    steps = int(round(CFG.duration_s / CFG.dt)) + 1
    for scn in scenarios:
        assert scn.source == "procedural" and scn.dt == pytest.approx(0.1) and scn.num_steps == steps == 201
        validate_scenario(scn)
        a = scn.agents
        assert a.valid.any(1).all()
        # pedestrians, vehicles, parked bicycles (cyclist), cones and barriers (obstacle)
        for cls, (lo, hi) in ((PEDESTRIAN, (0.5, 0.7)), (VEHICLE, (4.2, 8.5)), (CYCLIST, (1.6, 1.9))):
            assert ((a.length[a.cls == cls] >= lo) & (a.length[a.cls == cls] <= hi)).all(), cls
        cone = (a.cls == OBSTACLE) & (a.length < 1.0)
        assert (a.length[cone] == a.width[cone]).all() and (a.length[cone] >= 0.35).all()
        assert (
            (a.length[(a.cls == OBSTACLE) & ~cone] >= 1.8) & (a.width[(a.cls == OBSTACLE) & ~cone] == 0.4)
        ).all()
        static = (a.cls == CYCLIST) | (a.cls == OBSTACLE)
        assert not np.abs(a.vel[static]).any() and a.valid[static].all()
        assert scn.ego.length == pytest.approx(4.084) and scn.ego.width == pytest.approx(1.85)


def test_ego_never_touches_an_agent(scenarios):
    for scn in scenarios:
        e, a = scn.ego, scn.agents
        ce = box_corners(e.xy, e.yaw, e.length, e.width)  # (T, 4, 2)
        ca = box_corners(a.xy, a.yaw, a.length[:, None], a.width[:, None])  # (A, T, 4, 2)
        hit = boxes_overlap(ca, ce[None]) & a.valid
        assert not hit.any(), (scn.scenario_id, np.argwhere(hit)[:3])


def test_ego_stays_on_the_drivable_area(scenarios):
    for scn in scenarios:
        assert _inside_any(scn.ego.xy, scn.map.drivable).all(), scn.scenario_id


def test_ego_dynamics_within_limits(scenarios):
    for scn in scenarios:
        e = scn.ego
        speed = np.linalg.norm(e.vel, axis=1)
        accel = np.diff(speed) / scn.dt
        assert accel.max() <= CFG.ego_accel + 1e-6 and accel.min() >= -CFG.ego_max_decel - 1e-6
        yaw_rate = np.diff(np.unwrap(e.yaw)) / scn.dt
        # lateral acceleration: the speed envelope's bound, plus what path smoothing adds
        assert np.abs(speed[:-1] * yaw_rate).max() < 1.3 * CFG.lat_accel, scn.scenario_id
        top = max(hi for _, hi in STYLES[scn.meta["style"]].speed_limits)
        assert speed.max() <= CFG.ego_speed_factor_max * top + 0.1
        # velocity agrees with the motion of the box centre (yaw is the smoothed path heading)
        moved = np.diff(e.xy, axis=0) / scn.dt
        err = np.linalg.norm(moved - (e.vel[:-1] + e.vel[1:]) / 2, axis=1)
        assert (err < 0.1 * speed[:-1] + 0.3).all()


def test_ego_speeds_cover_the_real_scenes(scenarios):
    """The key-frame speeds of 20 drives span those of the two real nuScenes scenes (ego speed
    p50 5.1, p90 8.5 m/s at their key frames, top speed 9.8 m/s; docs/benchmarks.md): a median
    of urban driving, a p90 at least 7.5 m/s, the real top speed reached, some stops (the real
    scenes crawl at 1.6 m/s but never stop; nuScenes has many waits at junctions)."""
    speed = np.concatenate([np.linalg.norm(s.ego.vel[15:171:5], axis=1) for s in scenarios])
    assert 4.0 <= np.median(speed) <= 7.0
    assert np.percentile(speed, 90) >= 7.5 and speed.max() >= 9.8
    assert 0.02 <= np.mean(speed < 0.5) <= 0.3


def test_ego_slows_for_junction_turns(scenarios):
    """On the middle third of each junction turn (a connector of >= 45 deg) the ego is no faster
    than the lateral-acceleration bound sqrt(lat_accel * R), R = connector length / its heading
    change (a right turn of R = 11.9 m at 1.5 m/s^2: 4.22 m/s), with 10 % for the path smoothing
    and the IDM's lag."""
    turns = 0
    for scn in scenarios:
        e, m = scn.ego, scn.map
        speed = np.linalg.norm(e.vel, axis=1)
        for lane in scn.route.lanes:
            p = m.lanes[lane]
            h = np.unwrap(np.arctan2(np.diff(p[:, 1]), np.diff(p[:, 0])))
            length, turn = arc_length(p)[-1], abs(h[-1] - h[0])
            if not m.lane_is_connector[lane] or turn < np.pi / 4:
                continue
            d, s = np.array([point_to_polyline(x, p) for x in e.xy]).T
            mid = (d < 0.3) & (s > length / 3) & (s < 2 * length / 3)
            if mid.sum() < 2:  # the drive ended before (or started after) this turn
                continue
            bound = np.sqrt(CFG.lat_accel * length / turn)
            assert speed[mid].max() <= 1.1 * bound, (scn.scenario_id, lane, speed[mid].max(), bound)
            turns += 1
    assert turns >= 10


def test_ego_keeps_moving_and_follows_its_route(scenarios):
    travel = []
    for scn in scenarios:
        e, route = scn.ego, scn.route.polyline
        travel.append(arc_length(e.xy)[-1])
        assert np.linalg.norm(e.vel[0]) > 1.0  # starts moving
        for p in e.xy[::20]:
            assert point_to_polyline(p, route)[0] < 0.3
        _, s_end = point_to_polyline(e.xy[-1], route)
        assert arc_length(route)[-1] - s_end > 10.0  # the route goes on beyond the drive
        lanes = scn.route.lanes
        succ = scn.map.lane_successors
        for a, b in zip(lanes, lanes[1:], strict=False):
            assert b in succ[a] or b in (scn.map.lane_left[a], scn.map.lane_right[a])
    travel = np.array(travel)
    assert np.median(travel) > 80.0 and (travel > 40.0).mean() >= 0.8


def test_routes_turn_and_change_lanes(scenarios):
    turns = [
        any(scn.map.lane_is_connector[i] and _is_turn(scn, i) for i in scn.route.lanes) for scn in scenarios
    ]
    changes = [scn.meta["lane_changes"] > 0 for scn in scenarios]
    assert np.mean(turns) >= 0.5 and np.mean(changes) >= 0.2


def _is_turn(scn, lane: int) -> bool:
    p = scn.map.lanes[lane]
    h0, h1 = np.arctan2(*(p[1] - p[0])[::-1]), np.arctan2(*(p[-1] - p[-2])[::-1])
    return abs(np.angle(np.exp(1j * (h1 - h0)))) > np.pi / 4


def test_agents_touching_the_ego_are_removed():
    """A reckless ego (weak brakes, short gaps) does run into traffic; the generator then drops
    those agents and re-simulates, so the output still has no ego collision."""
    reckless = TrafficConfig(ego_max_decel=0.5, min_gap=0.5, headway=0.3, max_resim=1, num_vehicles=60)
    scn = generate_scenario(4, TownStyle.default(), reckless)
    assert scn.meta["resims"] == 1
    street_objects = sum(i.startswith("street_object_") for i in scn.agents.ids)  # off the road
    moving_and_parked = reckless.num_vehicles + reckless.num_parked + reckless.num_pedestrians
    assert scn.agents.num_agents - street_objects < moving_and_parked
    e, a = scn.ego, scn.agents
    ce = box_corners(e.xy, e.yaw, e.length, e.width)
    ca = box_corners(a.xy, a.yaw, a.length[:, None], a.width[:, None])
    assert not (boxes_overlap(ca, ce[None]) & a.valid).any()


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="duration_s"):
        generate_scenario(0, TownStyle.default(), TrafficConfig(duration_s=0.0))
    with pytest.raises(ValueError, match="lane_count_probs"):
        generate_scenario(0, TownStyle(lane_count_probs=(0.5, 0.5, 0.5)), TrafficConfig())
    with pytest.raises(ValueError, match="blocks too small"):
        generate_scenario(
            0,
            TownStyle(block_min=30.0, block_max=35.0, lane_counts=(3,), lane_count_probs=(1.0,)),
            TrafficConfig(),
        )
