"""The simulator's traffic: log replay (sim.traffic=log) and the log-following IDM vehicles
(sim.traffic=reactive), on hand-built tracks along a straight road (+x) and on real procedural
scenarios.

Hand-built geometry: a car (4.5 x 1.9 m) logged at 10 m/s along y = 0; the ego box is 4.084 x
1.85 m, so the bumper gap between the car and an ego ahead on the road is
``x_ego - 2.042 - x_car - 2.25``. With nuPlan's IDM (s0 = 1 m, T = 1.5 s, a = 1, b = 2 m/s^2)
the desired gap at 10 m/s behind a leader at 10 m/s is s* = 1 + 15 = 16 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from ntt.frames import to_ego
from ntt.scenario.procedural import generate_scenario
from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.scenario.schema import MapData, Tracks
from ntt.sim.traffic import TRAFFIC, EgoBox, LogTraffic, ReactiveConfig, ReactiveTraffic
from ntt.sim.traffic_idm import desired_gap, interaction_accel
from ntt.sim.traffic_paths import logged_paths
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH, OBSTACLE, PEDESTRIAN, VEHICLE

T, DT = 201, 0.1
CAR_HALF = 2.25
ROAD = MapData(
    lanes=[np.array([[-100.0, 0.0], [400.0, 0.0]])],
    lane_width=np.array([3.5]),
    lane_successors=[[]],
    lane_left=np.array([-1]),
    lane_right=np.array([-1]),
    lane_road=np.array([0]),
    lane_is_connector=np.array([False]),
    dividers=[],
    divider_solid=np.zeros(0, bool),
    boundaries=[],
    crossings=[],
    drivable=[],
)


def _agent(xy: np.ndarray, yaw: float, length: float, width: float, cls: int) -> dict:
    vel = np.gradient(xy, DT, axis=0)
    return {"xy": xy, "yaw": np.full(T, yaw), "vel": vel, "length": length, "width": width, "cls": cls}


def _straight(x0: float, speed: float, y: float = 0.0, length: float = 4.5, width: float = 1.9) -> dict:
    """A vehicle at constant speed along +x from (x0, y)."""
    x = x0 + speed * DT * np.arange(T)
    return _agent(np.stack([x, np.full(T, y)], -1), 0.0, length, width, VEHICLE)


def _tracks(*agents: dict, valid: np.ndarray | None = None) -> Tracks:
    return Tracks(
        xy=np.stack([a["xy"] for a in agents]),
        yaw=np.stack([a["yaw"] for a in agents]),
        vel=np.stack([a["vel"] for a in agents]),
        length=np.array([a["length"] for a in agents]),
        width=np.array([a["width"] for a in agents]),
        cls=np.array([a["cls"] for a in agents], dtype=np.int64),
        valid=np.ones((len(agents), T), bool) if valid is None else valid,
        ids=[f"a{i}" for i in range(len(agents))],
    )


def _ego_profile(x0: float, v0: float, accel: list[tuple[int, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Ego x (T,) and speed (T,) along +x from (x0, v0): ``accel`` lists (from step, m/s^2), the
    speed kept in [0, v0]."""
    x, v = np.zeros(T), np.zeros(T)
    x[0], v[0] = x0, v0
    for k in range(1, T):
        a = next((acc for step, acc in reversed(accel) if k - 1 >= step), 0.0)
        v[k] = min(max(v[k - 1] + a * DT, 0.0), v0)
        x[k] = x[k - 1] + (v[k - 1] + v[k]) / 2 * DT
    return x, v


def _run(traffic: LogTraffic, xy: np.ndarray, yaw: np.ndarray, speed: np.ndarray, start: int = 0) -> None:
    for t in range(start, T - 1):
        traffic.step(t, EgoBox(xy[t].copy(), float(yaw[t]), float(speed[t])))


def _along_x(x: np.ndarray) -> np.ndarray:
    return np.stack([x, np.zeros_like(x)], -1)


def _overlaps_ego(tracks: Tracks, a: int, exy: np.ndarray, eyaw: np.ndarray) -> np.ndarray:
    """(T,) bool: agent a's box overlaps the ego box at a step where a is valid."""
    ca = box_corners(tracks.xy[a], tracks.yaw[a], np.full(T, tracks.length[a]), np.full(T, tracks.width[a]))
    ce = box_corners(exy, eyaw, np.full(T, EGO_LENGTH), np.full(T, EGO_WIDTH))
    return boxes_overlap(ca, ce) & tracks.valid[a]


# --- the IDM ---------------------------------------------------------------------------------


def test_idm_terms_hand_worked() -> None:
    cfg = ReactiveConfig()
    # s* = s0 + v T + v dv / (2 sqrt(a b)) = 1 + 15 + 100 / (2 sqrt 2)
    assert desired_gap(np.array(10.0), np.array(10.0), cfg) == pytest.approx(16.0)
    assert desired_gap(np.array(10.0), np.array(0.0), cfg) == pytest.approx(16.0 + 100 / (2 * np.sqrt(2)))
    # a much faster leader: the dynamic term 7.5 - 125 / 2.83 < 0 is clamped, s* = s0
    assert desired_gap(np.array(5.0), np.array(30.0), cfg) == pytest.approx(1.0)
    # a (1 - (s* / gap)^2): gap 32 -> 1 - 1/4; the gap is clamped at s0 (standing, touching: 0)
    assert interaction_accel(np.array(10.0), np.array(10.0), np.array(32.0), np.array(1.0), cfg) == 0.75
    assert interaction_accel(np.array(0.0), np.array(0.0), np.array(0.0), np.array(1.0), cfg) == 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [("headway", -1.0), ("min_gap", 0.0), ("accel_max", -1.0), ("corridor_samples", 0), ("dt", float("nan"))],
)
def test_config_rejects_bad_values(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        ReactiveConfig(**{field: value})


def test_config_braking_limit_below_comfortable_deceleration() -> None:
    with pytest.raises(ValueError, match="max_decel"):
        ReactiveConfig(max_decel=1.0)


# --- log replay and the API ------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["log", "reactive"])
def test_steps_run_in_order(mode: str) -> None:
    log = _tracks(_straight(0.0, 10.0))
    with pytest.raises(ValueError, match="start"):
        TRAFFIC[mode](log, ROAD, T)
    traffic = TRAFFIC[mode](log, ROAD, 10)
    ego = EgoBox(np.array([100.0, 50.0]), 0.0, 0.0)
    with pytest.raises(ValueError, match="out of order"):
        traffic.step(11, ego)
    for t in range(10, T - 1):
        traffic.step(t, ego)
    with pytest.raises(ValueError, match="past the log"):
        traffic.step(T - 1, ego)


def test_log_traffic_replays_the_log_whatever_the_ego_does() -> None:
    log = _tracks(_straight(-30.0, 10.0), _straight(5.0, 0.0, y=-2.5))
    traffic = LogTraffic(log, ROAD, 5)
    arrays = (traffic.tracks.xy, traffic.tracks.yaw, traffic.tracks.vel, traffic.tracks.valid)
    rng = np.random.default_rng(0)
    exy = np.stack([rng.uniform(-30, 150, T), rng.uniform(-2, 2, T)], -1)  # jumps onto everything
    _run(traffic, exy, rng.uniform(-np.pi, np.pi, T), np.zeros(T), start=5)
    for name in ("xy", "yaw", "vel", "valid"):
        np.testing.assert_array_equal(getattr(traffic.tracks, name), getattr(log, name))
    # written in place: the simulation's observers hold these very arrays
    assert all(
        getattr(traffic.tracks, n) is a for n, a in zip(("xy", "yaw", "vel", "valid"), arrays, strict=True)
    )
    assert traffic.tracks.xy is not log.xy


# --- reactive vehicles -----------------------------------------------------------------------


def test_ego_on_its_log_far_enough_ahead_changes_nothing() -> None:
    """Car 30 m behind the ego (both 10 m/s): gap 25.708 m, a (1 - (16 / 25.708)^2) = 0.61 > 0 =
    the log's acceleration, so the car keeps its log exactly."""
    log = _tracks(_straight(-30.0, 10.0))
    x, v = _ego_profile(0.0, 10.0, [])
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, _along_x(x), np.zeros(T), v)
    np.testing.assert_allclose(traffic.tracks.xy, log.xy, atol=1e-9)
    np.testing.assert_allclose(traffic.tracks.vel, log.vel, atol=1e-9)


def test_vehicle_behind_a_stopping_ego_stops_at_the_minimum_gap_and_resumes() -> None:
    """The ego brakes at 2.5 m/s^2 from step 20 to a stop, stands until step 120, then drives
    off at 2 m/s^2: the car never touches it, creeps to the IDM standstill gap s0 = 1 m (it
    approaches s0 from above) and drives on behind the ego, never ahead of its log."""
    log = _tracks(_straight(-30.0, 10.0))
    x, v = _ego_profile(0.0, 10.0, [(20, -2.5), (120, 2.0)])
    traffic = ReactiveTraffic(log, ROAD, 0)
    xy = traffic.tracks.xy
    _run(traffic, _along_x(x), np.zeros(T), v)
    car = traffic.tracks
    assert car.xy is xy  # written in place
    np.testing.assert_array_equal(log.xy, _tracks(_straight(-30.0, 10.0)).xy)  # the log untouched
    gap = x - EGO_LENGTH / 2 - car.xy[0, :, 0] - CAR_HALF
    speed = np.linalg.norm(car.vel[0], axis=1)
    assert not _overlaps_ego(car, 0, _along_x(x), np.zeros(T)).any()
    assert gap.min() >= 1.0
    assert 1.0 <= gap[119] <= 1.2 and speed[119] < 0.1  # stopped at about s0 while the ego stands
    assert speed[-1] > 5.0 and car.xy[0, -1, 0] > car.xy[0, 119, 0] + 20.0  # resumed
    assert (car.xy[0, :, 0] <= log.xy[0, :, 0] + 1e-9).all()
    np.testing.assert_allclose(car.yaw[0], 0.0, atol=1e-9)  # the path's tangent
    np.testing.assert_allclose(car.vel[0, :, 1], 0.0, atol=1e-9)  # speed x tangent


def test_delayed_vehicle_catches_up_with_its_log_and_never_passes_it() -> None:
    """The car's log: 10 m/s from x = -30 for 3 s, braking at 2 m/s^2 to a stop at x = 25 at
    t = 8 s, then standing (a stop line). The ego stands across the lane at x = 10 until t = 6 s,
    then leaves northwards at 5 m/s. The car waits before the ego, 19 m behind its log, then
    closes in (at most 10 m/s, its top logged speed) and stops where the log stops: back on its
    log, exactly."""
    k = np.arange(T) * DT
    x = np.where(k <= 3.0, -30.0 + 10.0 * k, np.where(k <= 8.0, 0.0 + 10.0 * (k - 3) - (k - 3) ** 2, 25.0))
    log = _tracks(_agent(_along_x(x), 0.0, 4.5, 1.9, VEHICLE))
    exy = np.stack([np.full(T, 10.0), np.where(k <= 6.0, 0.0, 5.0 * (k - 6.0))], -1)
    eyaw = np.full(T, np.pi / 2)
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, exy, eyaw, np.where(k < 6.0, 0.0, 5.0))
    car = traffic.tracks.xy[0, :, 0]
    assert not _overlaps_ego(traffic.tracks, 0, exy, eyaw).any()
    assert log.xy[0, 60, 0] - car[60] > 15.0  # waiting before the ego
    assert (car <= log.xy[0, :, 0] + 1e-9).all()
    np.testing.assert_array_equal(traffic.tracks.xy[0, -20:], log.xy[0, -20:])
    assert np.linalg.norm(traffic.tracks.vel[0], axis=1).max() <= 10.0 + 1e-9


def test_vehicle_stops_before_an_ego_parked_across_its_lane() -> None:
    """The ego stands across the road at x = 40 (its box spans x in [40 - 0.925, 40 + 0.925]):
    the car stops with its front about s0 = 1 m before it."""
    log = _tracks(_straight(-30.0, 10.0))
    exy = np.tile([40.0, 0.0], (T, 1))
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, exy, np.full(T, np.pi / 2), np.zeros(T))
    front = traffic.tracks.xy[0, :, 0] + CAR_HALF
    gap = 40.0 - EGO_WIDTH / 2 - front
    assert not _overlaps_ego(traffic.tracks, 0, exy, np.full(T, np.pi / 2)).any()
    assert gap.min() >= 1.0 and gap[-1] <= 1.2
    assert np.linalg.norm(traffic.tracks.vel[0, -1]) < 0.1


@pytest.mark.parametrize(("ego_speed", "y0", "yields"), [(8.0, -30.0, False), (0.5, -6.0, True)])
def test_ego_crossing_the_lane_is_a_leader_unless_it_clears_in_time(
    ego_speed: float, y0: float, yields: bool
) -> None:
    """The ego crosses the road at x = 40 northwards from y = y0 at ``ego_speed``. At 8 m/s from
    y = -30 it is in the car's corridor (|y| < 1.15 + 2.04) for 0.8 s from t = 3.35 s, when the
    car's front is 33 m from it: the IDM would brake (1 - (51.4 / 33)^2 = -1.4 m/s^2), but the ego
    leaves the corridor within 0.8 s, and the car, accelerating at 1 m/s^2 from 10 m/s, would need
    2.9 s to get there: no leader, the car keeps its log. At 0.5 m/s from y = -6 it is there for
    about 13 s: the car stops before it and waits while it is there."""
    log = _tracks(_straight(-30.0, 10.0))
    y = y0 + ego_speed * DT * np.arange(T)
    exy = np.stack([np.full(T, 40.0), y], -1)
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, exy, np.full(T, np.pi / 2), np.full(T, ego_speed))
    err = np.abs(traffic.tracks.xy[0, :, 0] - log.xy[0, :, 0])
    assert not _overlaps_ego(traffic.tracks, 0, exy, np.full(T, np.pi / 2)).any()
    if yields:
        assert err.max() > 10.0
        blocking = np.abs(y) < 0.95 + 0.2 + EGO_LENGTH / 2  # the ego in the corridor
        assert (traffic.tracks.xy[0, blocking, 0] + CAR_HALF < 40.0 - EGO_WIDTH / 2).all()
    else:
        assert err.max() < 1e-9


def test_static_agents_and_pedestrians_replay_and_static_boxes_lead_nobody() -> None:
    """A parked car at x = 45, y = -2 reaches 0.1 m into the car's corridor (half width 0.95 +
    0.2) but not its box. The ego stands across the road at x = 60, so the car is delayed (by
    4.6 m when it reaches the parked car): it passes the parked car (never a leader) and stops
    about s0 before the ego. The ego's box overlaps a pedestrian crossing at x = 60 and a cone at
    (60, 1.8): they, and the parked car, replay the log all the same."""
    ped = _agent(
        np.stack([np.full(T, 60.0), -6.0 + 1.4 * DT * np.arange(T)], -1), np.pi / 2, 0.6, 0.6, PEDESTRIAN
    )
    cone = _agent(np.tile([60.0, 1.8], (T, 1)), 0.0, 0.4, 0.4, OBSTACLE)
    log = _tracks(_straight(-30.0, 10.0), _straight(45.0, 0.0, y=-2.0), ped, cone)
    exy, eyaw = np.tile([60.0, 0.0], (T, 1)), np.full(T, np.pi / 2)
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, exy, eyaw, np.zeros(T))
    assert _overlaps_ego(log, 2, exy, eyaw).any() and _overlaps_ego(log, 3, exy, eyaw).all()
    front = traffic.tracks.xy[0, -1, 0] + CAR_HALF
    assert 60.0 - EGO_WIDTH / 2 - 1.2 <= front <= 60.0 - EGO_WIDTH / 2 - 1.0
    for name in ("xy", "yaw", "vel", "valid"):
        np.testing.assert_array_equal(getattr(traffic.tracks, name)[1:], getattr(log, name)[1:])


def test_vehicle_follows_an_ego_cutting_in_ahead() -> None:
    """The ego (8 m/s along x, 1 m/s to the right) moves from the next lane (y = 3.5, x = 10) into
    the car's lane ahead of it within 3.5 s; the car, logged at 10 m/s, falls in behind it."""
    log = _tracks(_straight(-30.0, 10.0))
    k = np.arange(T) * DT
    exy = np.stack([10.0 + 8.0 * k, np.maximum(3.5 - 1.0 * k, 0.0)], -1)
    eyaw = np.where(k < 3.5, np.arctan2(-1.0, 8.0), 0.0)
    speed = np.where(k < 3.5, np.hypot(8.0, 1.0), 8.0)
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, exy, eyaw, speed)
    car = traffic.tracks
    assert not _overlaps_ego(car, 0, exy, eyaw).any()
    gap = exy[:, 0] - EGO_LENGTH / 2 - car.xy[0, :, 0] - CAR_HALF
    assert gap[-1] >= desired_gap(np.array(8.0), np.array(8.0), ReactiveConfig()) - 1.0  # s* = 13 m
    assert abs(np.linalg.norm(car.vel[0, -1]) - 8.0) < 0.5


def test_invalid_steps_stay_invalid() -> None:
    """A car logged at steps 30..150 with a gap at 80..89, delayed by the ego standing in its
    lane: it appears at its logged state, is invalid exactly where the log is."""
    valid = np.zeros((1, T), bool)
    valid[0, 30:151] = True
    valid[0, 80:90] = False
    log = _tracks(_straight(-30.0, 10.0), valid=valid)
    exy = np.tile([40.0, 0.0], (T, 1))
    traffic = ReactiveTraffic(log, ROAD, 0)
    _run(traffic, exy, np.zeros(T), np.zeros(T))
    np.testing.assert_array_equal(traffic.tracks.valid, valid)
    np.testing.assert_array_equal(traffic.tracks.xy[0, 30], log.xy[0, 30])  # enters as logged
    assert (log.xy[0, 100:151, 0] - traffic.tracks.xy[0, 100:151, 0]).min() > 10.0  # delayed
    front = traffic.tracks.xy[0, valid[0], 0] + CAR_HALF
    assert front.max() <= 40.0 - EGO_LENGTH / 2 - 1.0


def test_logged_paths_hand_worked() -> None:
    """An L: (0, 0) -> (10, 0) at 10 m/s, standing 5 steps, then (10, 0) -> (10, 10); steps 3 and
    4 invalid. Progress is the arc length (interpolated over the invalid steps), the grid runs
    on 20 m straight north past the end."""
    n = 31
    xy = np.concatenate(
        [
            np.stack([np.arange(11.0), np.zeros(11)], -1),
            np.tile([10.0, 0.0], (5, 1)),
            np.stack([np.full(10, 10.0), np.arange(1.0, 11.0)], -1),
            np.tile([10.0, 10.0], (5, 1)),
        ]
    )
    assert len(xy) == n
    valid = np.ones((1, n), bool)
    valid[0, 3:5] = False
    tracks = Tracks(
        xy[None],
        np.zeros((1, n)),
        np.gradient(xy, DT, axis=0)[None],
        np.array([4.5]),
        np.array([1.9]),
        np.array([VEHICLE]),
        valid,
    )
    paths = logged_paths(tracks, np.array([0]), extension=20.0, spacing=0.5)
    np.testing.assert_allclose(paths.progress[0, :16], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 10, 10, 10, 10, 10])
    assert paths.progress[0, -1] == 20.0 and (paths.first[0], paths.last[0]) == (0, n - 1)
    p, tan = paths.at(np.array([0, 0, 0]), np.array([4.25, 14.0, 35.0]))
    np.testing.assert_allclose(p, [[4.25, 0.0], [10.0, 4.0], [10.0, 25.0]], atol=1e-9)
    np.testing.assert_allclose(tan, [[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]], atol=1e-9)


# --- real scenarios --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [2000000, 2000002])
def test_ego_on_its_log_reproduces_a_real_log(seed: int) -> None:
    """The ego drives its own log from step 15: every vehicle keeps its log (measured: mean and
    max position error 0.000 m over 20 s; in 2000002 the ego leads a vehicle the whole time with
    IDM terms down to -1.7 m/s^2, never below the log's own deceleration)."""
    scn = generate_scenario(seed)
    ego, start = scn.ego, 15
    traffic = ReactiveTraffic(scn.agents, scn.map, start)
    assert scn.num_steps == T
    _run(traffic, ego.xy, ego.yaw, np.linalg.norm(ego.vel, axis=1), start=start)
    valid = scn.agents.valid
    err = np.linalg.norm(traffic.tracks.xy - scn.agents.xy, axis=-1)[valid]
    assert len(traffic.paths.agent) >= 20
    assert err.mean() < 0.01 and err.max() < 0.1
    np.testing.assert_array_equal(traffic.tracks.valid, valid)


def test_real_scenario_ego_halting_at_the_start() -> None:
    """2000002: the ego stands at its step-15 pose. The vehicle behind it stops about s0 behind
    it; no reactive vehicle's box ever overlaps the ego's; everything not reactive replays the log."""
    scn = generate_scenario(2000002)
    start = 15
    exy, eyaw = np.tile(scn.ego.xy[start], (T, 1)), np.full(T, scn.ego.yaw[start])
    traffic = ReactiveTraffic(scn.agents, scn.map, start)
    _run(traffic, exy, eyaw, np.zeros(T), start=start)
    tr, log = traffic.tracks, scn.agents
    reactive = traffic.paths.agent
    err = np.linalg.norm(tr.xy - log.xy, axis=-1).max(1)
    follower = int(np.argmax(err))
    assert follower in reactive and err[follower] > 10.0
    back = to_ego(tr.xy[follower, -1], exy[0], float(eyaw[0]))  # straight behind the ego
    assert back[0] < 0 and abs(back[1]) < 0.5
    gap = -back[0] - tr.length[follower] / 2 - EGO_LENGTH / 2
    assert 1.0 <= gap <= 1.2 and np.linalg.norm(tr.vel[follower, -1]) < 0.1
    assert not any(_overlaps_ego(tr, a, exy, eyaw).any() for a in reactive)
    others = np.setdiff1d(np.arange(log.num_agents), reactive)
    assert (log.cls[others] != VEHICLE).sum() > 40  # pedestrians and objects among them
    for name in ("xy", "yaw", "vel"):
        np.testing.assert_array_equal(getattr(tr, name)[others], getattr(log, name)[others])
    np.testing.assert_array_equal(tr.valid, log.valid)
