"""The procedural town: lane graph, junction geometry, determinism, helpers (hand-worked)."""

from __future__ import annotations

import numpy as np
import pytest

from ntt.frames import wrap_angle
from ntt.scenario.procedural import TownStyle, TrafficConfig, build_town, generate_scenario
from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.scenario.procedural.expert import drive_length
from ntt.scenario.procedural.junctions import bezier
from ntt.scenario.procedural.paths import lane_values, make_paths, speed_envelope, stack_entries
from ntt.vocabulary import LEFT, RIGHT, STRAIGHT

STYLES = [TownStyle.default(), TownStyle.heldout()]


@pytest.fixture(scope="module", params=[s.name for s in STYLES])
def towns(request):
    style = TownStyle.default() if request.param == "default" else TownStyle.heldout()
    return style, [build_town(np.random.default_rng(seed), style) for seed in range(6)]


def _end_heading(p: np.ndarray, end: bool) -> float:
    d = p[-1] - p[-2] if end else p[1] - p[0]
    return float(np.arctan2(d[1], d[0]))


def test_successors_continue_their_lane(towns):
    _, ts = towns
    for town in ts:
        m = town.map
        for i, succ in enumerate(m.lane_successors):
            assert succ, f"lane {i} is a dead end"
            for j in succ:
                assert np.linalg.norm(m.lanes[i][-1] - m.lanes[j][0]) < 0.1
                dh = wrap_angle(_end_heading(m.lanes[j], False) - _end_heading(m.lanes[i], True))
                assert abs(dh) < np.deg2rad(10), (i, j, np.rad2deg(dh))


def test_lane_graph_attributes(towns):
    style, ts = towns
    for town in ts:
        m = town.map
        road = ~m.lane_is_connector
        assert ((m.lane_width >= style.lane_width_min) & (m.lane_width <= style.lane_width_max)).all()
        for i in np.flatnonzero(road):
            for nb, back in ((m.lane_left[i], m.lane_right), (m.lane_right[i], m.lane_left)):
                if nb >= 0:  # neighbours are mutual, on the same road, same direction, one width apart
                    assert back[nb] == i and m.lane_road[nb] == m.lane_road[i]
                    mid = len(m.lanes[i]) // 2
                    assert (
                        abs(wrap_angle(_end_heading(m.lanes[i], True) - _end_heading(m.lanes[nb], True)))
                        < 0.05
                    )
                    gap = np.linalg.norm(m.lanes[i][mid] - m.lanes[nb][mid])
                    assert gap == pytest.approx(m.lane_width[i], abs=0.05)
        assert (m.lane_left[m.lane_is_connector] == -1).all() and (
            m.lane_right[m.lane_is_connector] == -1
        ).all()
        # a road id holds both directions of one road; a junction id only connectors
        for rid in np.unique(m.lane_road[road]):
            lanes = np.flatnonzero(m.lane_road == rid)
            assert not m.lane_is_connector[lanes].any()
            h = np.array([_end_heading(m.lanes[i], True) for i in lanes])
            assert (np.abs(wrap_angle(h - h[0])) > 2.5).any()
        assert not set(m.lane_road[road]) & set(m.lane_road[~road])
        # every connector joins a lane ending at its start to one starting at its end
        pred = m.lane_predecessors()
        for c in np.flatnonzero(m.lane_is_connector):
            assert len(pred[c]) == 1 and len(m.lane_successors[c]) == 1
            assert not m.lane_is_connector[pred[c][0]] and not m.lane_is_connector[m.lane_successors[c][0]]


def test_junction_kinds_turns_and_curves(towns):
    style, ts = towns
    degrees, turns, counts, bent = set(), set(), set(), 0
    for town in ts:
        degrees |= set(town.network.degree().tolist())
        turns |= set(town.lane_turn[town.map.lane_is_connector].tolist())
        counts |= set(town.network.lanes_per_dir.tolist())
        for ref in town.network.reference:
            chord = ref[-1] - ref[0]
            n = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
            bent += np.abs((ref - ref[0]) @ n).max() > 1.0
        assert town.map.divider_solid.any() and (~town.map.divider_solid).any()
        assert len(town.map.crossings) > 0 and all(len(c) == 4 for c in town.map.crossings)
        assert (town.conflict == town.conflict.T).all() and not town.conflict.diagonal().any()
    assert {3, 4} <= degrees
    assert {STRAIGHT, LEFT, RIGHT} <= turns
    assert counts <= {1, 2, 3} and len(counts) >= 2
    assert bent > 0


def test_speed_limits_by_road_class_and_gentle_fast_roads(towns):
    """A road's limit lies in the range of its lane count, both directions share it, a connector
    has the lower of its two lanes' limits; a fast road bends no tighter than v^2 /
    curve_design_accel (16 m/s at 1.5 m/s^2: 171 m), and the towns mix slow and fast roads."""
    style, ts = towns
    limits = []
    for town in ts:
        m, net, lim = town.map, town.network, town.speed_limit
        road = ~m.lane_is_connector
        lo, hi = np.asarray(style.speed_limits)[net.lanes_per_dir[m.lane_road[road]] - 1].T
        assert ((lim[road] >= lo) & (lim[road] <= hi)).all()
        assert np.array_equal(lim[road], net.speed_limit[m.lane_road[road]])
        pred = m.lane_predecessors()
        for c in np.flatnonzero(m.lane_is_connector):
            assert lim[c] == min(lim[pred[c][0]], lim[m.lane_successors[c][0]])
        for e, ref in enumerate(net.reference):
            h = np.unwrap(np.arctan2(np.diff(ref[:, 1]), np.diff(ref[:, 0])))
            step = np.linalg.norm(np.diff(ref, axis=0), axis=1)
            kappa = np.abs(np.diff(h)) / ((step[1:] + step[:-1]) / 2)  # discrete curvature (1/m)
            radius = max(style.min_curve_radius, net.speed_limit[e] ** 2 / style.curve_design_accel)
            assert kappa.max(initial=0.0) <= 1.05 / radius, (e, 1 / kappa.max(), radius)
        limits.append(net.speed_limit)
    limits = np.concatenate(limits)
    assert limits.min() < 9.0 and limits.max() > 14.0


def test_lane_values_and_drive_length_by_hand():
    """Path 0 runs on lanes 0 (0-60 m) and 1 (40-200 m; a lane change on 40-60 m); path 1 on lane
    2 (0-30 m). Limits 10, 5, 8 m/s: path 0 gets 10 before 40 m, 5 from 40 m on (the slower of
    the two on 40-60), path 1 gets 8 everywhere, past its end too."""
    paths = make_paths([np.array([[0.0, 0.0], [200.0, 0.0]]), np.array([[0.0, 0.0], [30.0, 0.0]])])
    entries = [[(0, 0.0, 0.0, 60.0), (1, -20.0, 40.0, 200.0)], [(2, 0.0, 0.0, 30.0)]]
    speed = np.array([10.0, 5.0, 8.0])
    got = lane_values(paths, stack_entries(entries), speed)
    assert (got[0, :40] == 10.0).all() and (got[0, 40:] == 5.0).all() and (got[1] == 8.0).all()
    # from 0 m for 10 s: 4 s to 40 m at 10 m/s, then 6 s at 5 m/s: 70 m
    assert drive_length(entries[0], speed, 0.0, 10.0) == pytest.approx(70.0)
    # from 20 m for 3 s: 2 s to 40 m, then 5 m: 25 m; a path that ends first: 200 - 20 m
    assert drive_length(entries[0], speed, 20.0, 3.0) == pytest.approx(25.0)
    assert drive_length(entries[0], speed, 20.0, 100.0) == pytest.approx(180.0)


def test_speed_envelope_brakes_for_a_lower_limit_ahead():
    """15 m/s on the first 100 m of a straight path, 8 m/s after: the envelope reaches 8 at 100 m
    and, braking at 1.5 m/s^2, is sqrt(64 + 2 * 1.5 * d) d m before it (20 m: 11.14, 40 m:
    13.56), 15 from sqrt((225 - 64) / 3) = 53.7 m before on."""
    paths = make_paths([np.array([[0.0, 0.0], [200.0, 0.0]])])
    v_des = np.where(np.arange(paths.xy.shape[1]) < 100, 15.0, 8.0)[None]
    env = speed_envelope(paths, v_des, lat_accel=1.5, decel=1.5)[0]
    assert env[100] == pytest.approx(8.0) and env[150] == pytest.approx(8.0)
    assert env[80] == pytest.approx(np.sqrt(124.0)) and env[60] == pytest.approx(np.sqrt(184.0))
    assert env[46] == pytest.approx(15.0) and env[47] < 15.0


def test_turn_lanes_come_from_inner_and_outer_lanes(towns):
    """Left turns leave from the innermost lane, right turns from the outermost, except where a
    lane has no straight-on movement (the middle lane of a T stem turns with its neighbours)."""
    _, ts = towns
    for town in ts:
        m, pred = town.map, town.map.lane_predecessors()
        for c in np.flatnonzero(m.lane_is_connector):
            src = pred[c][0]
            straight_on = any(town.lane_turn[k] == STRAIGHT for k in m.lane_successors[src])
            if town.lane_turn[c] == LEFT and straight_on:
                assert m.lane_left[src] == -1
            if town.lane_turn[c] == RIGHT and straight_on:
                assert m.lane_right[src] == -1


def test_same_seed_same_bytes_other_seed_other_world():
    cfg = TrafficConfig(duration_s=5.0)
    a, b = generate_scenario(11, TownStyle.default(), cfg), generate_scenario(11, TownStyle.default(), cfg)

    def arrays(s):
        m = s.map
        return [
            s.ego.xy,
            s.ego.yaw,
            s.ego.vel,
            s.agents.xy,
            s.agents.yaw,
            s.agents.valid,
            s.route.polyline,
            *m.lanes,
            *m.boundaries,
        ]

    for x, y in zip(arrays(a), arrays(b), strict=True):
        assert x.tobytes() == y.tobytes()
    c = generate_scenario(12, TownStyle.default(), cfg)
    assert c.ego.xy.shape == a.ego.xy.shape and not np.array_equal(c.ego.xy, a.ego.xy)


def test_bezier_right_angle_is_a_quarter_circle():
    # from (r, 0) heading +y to (0, r) heading -x: the quarter circle of radius r about the origin
    r = 10.0
    pts = bezier(
        np.array([[r, 0.0]]), np.array([[0.0, 1.0]]), np.array([[0.0, r]]), np.array([[-1.0, 0.0]]), 33
    )[0]
    assert np.allclose(pts[0], [r, 0]) and np.allclose(pts[-1], [0, r])
    assert np.abs(np.linalg.norm(pts, axis=1) - r).max() < 0.03 * r


def test_boxes_overlap_against_dense_sampling():
    rng = np.random.default_rng(0)
    for _ in range(300):
        xy = rng.uniform(-4, 4, (2, 2))
        yaw, size = rng.uniform(-np.pi, np.pi, 2), rng.uniform(0.5, 5.0, (2, 2))
        ca = box_corners(xy[0], yaw[0], size[0, 0], size[0, 1])
        cb = box_corners(xy[1], yaw[1], size[1, 0], size[1, 1])
        # slow reference: a grid of points in box a, is any inside box b?
        u = np.stack(np.meshgrid(np.linspace(-0.5, 0.5, 60), np.linspace(-0.5, 0.5, 60)), -1).reshape(-1, 2)
        c, s = np.cos(yaw[0]), np.sin(yaw[0])
        p = xy[0] + (u * size[0]) @ np.array([[c, s], [-s, c]])
        c, s = np.cos(yaw[1]), np.sin(yaw[1])
        q = (p - xy[1]) @ np.array([[c, -s], [s, c]])
        inside = ((np.abs(q[:, 0]) <= size[1, 0] / 2) & (np.abs(q[:, 1]) <= size[1, 1] / 2)).any()
        got = bool(boxes_overlap(ca, cb))
        if inside:
            assert got
        elif got:  # overlap thinner than the grid: the boxes must nearly touch
            assert np.min(np.linalg.norm(p[:, None] - cb.mean(0), axis=-1)) < np.hypot(*size[1]) / 2 + 0.2


def test_speed_envelope_matches_slow_reference():
    t = np.linspace(0, np.pi / 2, 40)
    poly = np.concatenate(
        [
            np.stack([np.linspace(-60, 0, 61), np.zeros(61)], 1)[:-1],
            np.stack([10 * np.sin(t), 10 - 10 * np.cos(t)], 1),
        ]
    )
    paths = make_paths([poly])
    env = speed_envelope(paths, np.array([12.0]), lat_accel=2.0, decel=1.5)[0]
    lim = np.minimum(144.0, 2.0 / np.maximum(np.abs(paths.curvature[0]), 1e-9))
    s = np.arange(len(lim)) * paths.ds
    ref = np.array(
        [np.sqrt(min(lim[j] + 2 * 1.5 * (s[j] - s[i]) for j in range(i, len(lim)))) for i in range(len(lim))]
    )
    assert np.allclose(env, ref)
    assert env[0] == pytest.approx(12.0) and env[70] < np.sqrt(2.0 * 10.0) + 0.3  # sqrt(a_lat r) in the bend
