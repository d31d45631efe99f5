"""Closed-loop metrics (ntt.sim.metrics) on hand-built drives: a straight road of three 3.5 m lanes
(lane 0 eastbound at y = -1.75, lane 1 westbound at y = +1.75, lane 2 eastbound at y = -5.25;
drivable y in [-7, 3.5]) and a junction with a straight and a right-turn connector. The ego box is
4.084 x 1.85 m (half 2.042 x 0.925); agent cars 4.5 x 1.9 m. Every expected value is worked by hand
in the comments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ntt.geometry import arc_length, headings, interpolate_at
from ntt.scenario.procedural import generate_scenario
from ntt.scenario.schema import MapData, Route, Tracks
from ntt.sim.metrics import ClosedLoopMetricConfig, CollisionType, Drive, aggregate, score_drive
from ntt.sim.metrics.collisions import box_overlaps, find_collisions
from ntt.sim.metrics.comfort import comfort_checks
from ntt.sim.metrics.drivable import on_drivable
from ntt.sim.metrics.lanes import ego_lanes, in_one_lane
from ntt.sim.metrics.scores import closed_loop_score, pdm_score
from ntt.sim.metrics.ttc import time_to_collision
from ntt.vocabulary import OBSTACLE, PEDESTRIAN, VEHICLE

DT = 0.1
CFG = ClosedLoopMetricConfig()
XS = np.linspace(-50.0, 250.0, 31)


def _line(x: np.ndarray, y: float) -> np.ndarray:
    return np.stack([x, np.full_like(x, y)], 1)


def map_data(
    lanes: list[np.ndarray],
    successors: list[list[int]],
    road: list[int],
    connector: list[bool],
    drivable: list[np.ndarray],
) -> MapData:
    n = len(lanes)
    return MapData(
        lanes=lanes,
        lane_width=np.full(n, 3.5),
        lane_successors=successors,
        lane_left=np.full(n, -1),
        lane_right=np.full(n, -1),
        lane_road=np.array(road),
        lane_is_connector=np.array(connector),
        dividers=[],
        divider_solid=np.zeros(0, dtype=bool),
        boundaries=[],
        crossings=[],
        drivable=drivable,
    )


ROAD = map_data(
    [_line(XS, -1.75), _line(XS[::-1], 1.75), _line(XS, -5.25)],
    [[], [], []],
    [0, 0, 0],
    [False, False, False],
    [np.array([[-50.0, -7.0], [250.0, -7.0], [250.0, 3.5], [-50.0, 3.5]])],
)
ROUTE = Route(lanes=[0], polyline=_line(XS, -1.75))

# junction: road A (lane 0) east to x = 0; connectors: lane 1 straight to road B (lane 3), lane 2 a
# right turn (radius 8 m about (0, -9.75)) to road C (lane 4, southbound along x = 8)
_THETA = np.linspace(0.0, math.pi / 2, 13)
_RIGHT = np.stack([8.0 * np.sin(_THETA), -9.75 + 8.0 * np.cos(_THETA)], 1)
JUNCTION = map_data(
    [
        _line(np.linspace(-60.0, 0.0, 7), -1.75),
        _line(np.linspace(0.0, 20.0, 5), -1.75),
        _RIGHT,
        _line(np.linspace(20.0, 100.0, 9), -1.75),
        np.stack([np.full(9, 8.0), np.linspace(-9.75, -89.75, 9)], 1),
    ],
    [[1, 2], [3], [4], [], []],
    [0, 1, 1, 2, 3],
    [False, True, True, False, False],
    [np.array([[-60.0, -100.0], [100.0, -100.0], [100.0, 5.0], [-60.0, 5.0]])],
)
STRAIGHT_ROUTE = Route(
    lanes=[0, 1, 3],
    polyline=np.concatenate([JUNCTION.lanes[0], JUNCTION.lanes[1][1:], JUNCTION.lanes[3][1:]]),
)


def constant(x0: float, y0: float, speed: float, steps: int, yaw: float = 0.0) -> tuple[np.ndarray, ...]:
    """xy (T, 2), yaw (T,), speed (T,) of a constant-velocity track."""
    t = np.arange(steps) * DT
    xy = np.stack([x0 + speed * t * math.cos(yaw), y0 + speed * t * math.sin(yaw)], 1)
    return xy, np.full(steps, yaw), np.full(steps, speed)


def from_speeds(x0: float, y0: float, speed: np.ndarray) -> tuple[np.ndarray, ...]:
    """An eastbound track whose speed follows ``speed`` (T,) (positions by the trapezoid rule)."""
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * DT)])
    return np.stack([x0 + s, np.full_like(s, y0)], 1), np.zeros(len(speed)), speed


def agents(steps: int, *specs: tuple) -> Tracks:
    """Tracks of agents given as (xy (T, 2), yaw (T,), speed (T,), length, width, cls)."""
    if not specs:
        z = np.zeros((0, steps))
        return Tracks(
            np.zeros((0, steps, 2)),
            z,
            np.zeros((0, steps, 2)),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, dtype=int),
            z.astype(bool),
        )
    xy = np.stack([s[0] for s in specs])
    yaw = np.stack([s[1] for s in specs])
    speed = np.stack([s[2] for s in specs])
    vel = speed[..., None] * np.stack([np.cos(yaw), np.sin(yaw)], -1)
    return Tracks(
        xy,
        yaw,
        vel,
        np.array([s[3] for s in specs], dtype=float),
        np.array([s[4] for s in specs], dtype=float),
        np.array([s[5] for s in specs]),
        np.ones(yaw.shape, dtype=bool),
    )


def car(track: tuple[np.ndarray, ...]) -> tuple:
    return (*track, 4.5, 1.9, VEHICLE)


def drive(
    ego: tuple[np.ndarray, ...],
    *others: tuple,
    expert: tuple[np.ndarray, ...] | None = None,
    m: MapData = ROAD,
    route: Route = ROUTE,
) -> Drive:
    xy, yaw, speed = ego
    expert = ego if expert is None else expert
    return Drive(xy, yaw, speed, agents(len(xy), *others), m, route, expert[0], expert[1], DT)


def collisions_of(d: Drive):
    return find_collisions(d, box_overlaps(d), ego_lanes(d).spans_lanes, CFG)


def ttc_of(d: Drive) -> np.ndarray:
    where = ego_lanes(d)
    return time_to_collision(d, collisions_of(d), where.spans_lanes, where.in_junction, CFG)


# ---------------------------------------------------------------- collisions


def test_stopped_ego_rear_ended_is_not_at_fault():
    # the ego stands at x = 0 (rear at -2.042); a car from x = -10 at 5 m/s: its front (x + 2.25)
    # reaches -2.042 when x >= -4.292, i.e. after 5.708 m = 11.4 steps: step 12
    ego = constant(0.0, -1.75, 0.0, 30)
    d = drive(ego, car(constant(-10.0, -1.75, 5.0, 30)), expert=constant(0.0, -1.75, 5.0, 30))
    c = collisions_of(d)
    assert c.step.tolist() == [12]
    assert c.kind.tolist() == [CollisionType.STOPPED_EGO]
    assert not c.at_fault.any()
    s = score_drive(d)
    assert (s["no_at_fault_collisions"], s["collisions"], s["collisions_all"]) == (1.0, 0.0, 1.0)


def test_moving_ego_hit_from_behind_is_not_at_fault():
    # ego at 5 m/s, a car 10 m behind at 10 m/s: the 5.708 m gap closes at 5 m/s: step 12
    d = drive(constant(0.0, -1.75, 5.0, 30), car(constant(-10.0, -1.75, 10.0, 30)))
    c = collisions_of(d)
    assert (c.step.tolist(), c.kind.tolist(), c.at_fault.tolist()) == (
        [12],
        [CollisionType.ACTIVE_REAR],
        [False],
    )
    assert score_drive(d)["no_at_fault_collisions"] == 1.0


def test_front_into_stopped_car_is_at_fault():
    # ego front 2.042 + 0.5 t reaches the parked car's rear 15 - 2.25 = 12.75 at t = 21.4: step 22
    d = drive(constant(0.0, -1.75, 5.0, 40), car(constant(15.0, -1.75, 0.0, 40)))
    c = collisions_of(d)
    assert (c.step.tolist(), c.kind.tolist(), c.at_fault.tolist()) == (
        [22],
        [CollisionType.STOPPED_TRACK],
        [True],
    )
    s = score_drive(d)
    assert (s["no_at_fault_collisions"], s["collisions"], s["cls"], s["pdms"]) == (0.0, 1.0, 0.0, 0.0)
    # 39 steps of 0.5 m = 19.5 m driven, one at-fault collision
    assert s["distance_m"] == pytest.approx(19.5)
    assert s["collisions_per_km"] == pytest.approx(1000.0 / 19.5)


def test_front_into_slower_car_is_at_fault():
    # ego 10 m/s, a car ahead at x = 20 going 2 m/s: the gap 20 - 2.25 - 2.042 = 15.708 m closes by
    # 0.8 m per step: 19.6 steps, step 20; the ego's front edge meets the car's rear
    d = drive(constant(0.0, -1.75, 10.0, 30), car(constant(20.0, -1.75, 2.0, 30)))
    c = collisions_of(d)
    assert (c.step.tolist(), c.kind.tolist(), c.at_fault.tolist()) == (
        [20],
        [CollisionType.ACTIVE_FRONT],
        [True],
    )


def test_collisions_with_obstacles_and_a_pedestrian():
    cone = (*constant(10.0, -1.75, 0.0, 40), 0.5, 0.5, OBSTACLE)
    second = (*constant(15.0, -1.75, 0.0, 40), 0.5, 0.5, OBSTACLE)
    ego = constant(0.0, -1.75, 5.0, 40)
    # nuPlan: objects tolerate one collision: 1 - 1/2 = 0.5; two give 1 - 2/2 = 0
    assert score_drive(drive(ego, cone))["no_at_fault_collisions"] == 0.5
    assert score_drive(drive(ego, cone, second))["no_at_fault_collisions"] == 0.0
    # a pedestrian walking slowly ahead, hit by the front: 1 - 1/1 = 0
    walker = (*constant(12.0, -1.75, 0.5, 40), 0.6, 0.6, PEDESTRIAN)
    assert score_drive(drive(ego, walker))["no_at_fault_collisions"] == 0.0


SIDE_YAW = math.atan2(0.875, 5.0)  # 0.875 m/s sideways at 5 m/s forward: 0.1733 rad
SIDE_SPEED = math.hypot(0.875, 5.0)


def test_side_swipe_while_straddling_lanes_is_at_fault():
    # the ego drifts left from lane 2 (y = -5.25) towards lane 0's car alongside (1 m behind the
    # ego's centre). Its left edge meets the car's right side (y = -2.7) at the car's front corner
    # (x + 1.25 relative) once the ego centre passes y = -3.858: step 16 (y = -3.85), where its
    # left corners lie on lane 0 and its right corners on lane 2 (not connected): it spans two
    # lanes; its front edge (x >= +1.85 relative) is ahead of the car (<= +1.25): lateral
    ego = constant(0.0, -5.25, SIDE_SPEED, 30, yaw=SIDE_YAW)
    d = drive(ego, car(constant(-1.0, -1.75, 5.0, 30)), expert=constant(0.0, -5.25, 5.0, 30))
    c = collisions_of(d)
    assert (c.step.tolist(), c.kind.tolist(), c.at_fault.tolist()) == (
        [16],
        [CollisionType.ACTIVE_LATERAL],
        [True],
    )
    assert ego_lanes(d).spans_lanes[16]
    assert score_drive(d)["no_at_fault_collisions"] == 0.0


def test_side_swipe_by_a_car_cutting_in_is_not_at_fault():
    # the mirror case: the ego keeps lane 0 (its corners at y = -1.75 +- 0.925, all on lane 0) and
    # a car drifts in from lane 2; its front-left corner (y + 1.324, x - 1 + 2.052) reaches the
    # ego's right side (y = -2.675) once its centre passes y = -3.999: step 15; lateral, in one lane
    d = drive(constant(0.0, -1.75, 5.0, 30), car(constant(-1.0, -5.25, SIDE_SPEED, 30, yaw=SIDE_YAW)))
    c = collisions_of(d)
    assert (c.step.tolist(), c.kind.tolist(), c.at_fault.tolist()) == (
        [15],
        [CollisionType.ACTIVE_LATERAL],
        [False],
    )
    assert not ego_lanes(d).spans_lanes.any()
    assert score_drive(d)["no_at_fault_collisions"] == 1.0


def test_corners_in_one_lane_as_nuplan():
    # lanes: 0 -> 1 and 2 -> 1 (two connectors merging into lane 1); lane 3 runs beside lane 0
    successor = np.zeros((4, 4), dtype=bool)
    successor[0, 1] = successor[2, 1] = True

    def corners(*lanes_of_corners: tuple[int, ...]) -> np.ndarray:  # FL, RL, RR, FR
        on = np.zeros((1, 4, 4), dtype=bool)
        for c, lanes in enumerate(lanes_of_corners):
            on[0, c, list(lanes)] = True
        return on

    cases = {
        "all on lane 0": (corners((0,), (0,), (0,), (0,)), True),
        "rear on 0, front on its successor 1": (corners((1,), (0,), (0,), (1,)), True),
        "left on 0, right on the lane beside, 3": (corners((0,), (0,), (3,), (3,)), False),
        "rear on the two merging lanes 0 and 2": (corners((1,), (0,), (2,), (1,)), False),
        "a corner on no lane": (corners((0,), (0,), (), (0,)), False),
    }
    for name, (on, expected) in cases.items():
        assert in_one_lane(on, successor).tolist() == [expected], name


def test_a_continuing_overlap_is_one_collision():
    # the ego drives into a parked car and through it: one collision, at its first step
    d = drive(constant(0.0, -1.75, 5.0, 60), car(constant(15.0, -1.75, 0.0, 60)))
    s = score_drive(d)
    assert (s["collisions"], s["collisions_all"]) == (1.0, 1.0)


# ---------------------------------------------------------------- drivable area


def test_driving_off_the_road_fails_dac():
    # the ego slides south (yaw 0) from lane 2 at 1 m/s: its right corners (y - 0.925) pass the
    # tolerance (y = -7.3) once y < -6.375: steps 12..29 of 30 are off
    xy = np.stack([np.arange(30) * 0.5, -5.25 - 0.1 * np.arange(30)], 1)
    s = score_drive(drive((xy, np.zeros(30), np.full(30, 5.0))))
    assert s["drivable_area_compliance"] == 0.0
    assert s["offroad_share"] == pytest.approx(18 / 30)
    assert s["cls"] == 0.0


@pytest.mark.parametrize(("over", "dac"), [(0.2, 1.0), (0.4, 0.0)])
def test_drivable_area_tolerance(over, dac):
    # the right corners `over` m beyond the road's edge y = -7 for the whole drive (tolerance 0.3)
    s = score_drive(drive(constant(0.0, -7.0 + 0.925 - over, 5.0, 30)))
    assert s["drivable_area_compliance"] == dac
    assert s["offroad_share"] == 1.0 - dac


def test_point_in_non_convex_polygon():
    # an L: the square [0, 10]^2 without its top-right quarter [5, 10]^2, given open (not closed)
    ell = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [5.0, 5.0], [5.0, 10.0], [0.0, 10.0]])
    points = np.array([[2.0, 2.0], [8.0, 2.0], [2.0, 8.0], [8.0, 8.0], [5.2, 8.0], [-0.2, 3.0], [11.0, 11.0]])
    # inside, inside, inside, in the notch, 0.2 m into the notch, 0.2 m left of the square, far
    assert on_drivable(points, [ell], 0.3).tolist() == [True, True, True, False, True, True, False]
    assert on_drivable(points, [ell], 0.0).tolist() == [True, True, True, False, False, False, False]
    assert on_drivable(points, [], 0.3).tolist() == [False] * 7


# ---------------------------------------------------------------- driving direction


@pytest.mark.parametrize(("speed", "ddc"), [(1.5, 1.0), (3.0, 0.5), (8.0, 0.0)])
def test_driving_against_the_lane(speed, ddc):
    # eastbound on the westbound lane 1: `speed` m against its direction in every 1 s window
    s = score_drive(drive(constant(0.0, 1.75, speed, 30)))
    assert s["wrong_way_m"] == pytest.approx(speed)
    assert s["driving_direction_compliance"] == ddc


def test_driving_with_the_lane_is_compliant():
    s = score_drive(drive(constant(0.0, -1.75, 8.0, 30)))
    assert (s["wrong_way_m"], s["driving_direction_compliance"]) == (0.0, 1.0)


# ---------------------------------------------------------------- progress


def test_standing_still_makes_no_progress():
    # expert: 10 m/s for 49 steps = 49 m; ego: 0 m; EP = max(0, 2) / max(49, 2) (nuPlan's floor)
    d = drive(constant(0.0, -1.75, 0.0, 50), expert=constant(0.0, -1.75, 10.0, 50))
    s = score_drive(d)
    assert s["ego_progress_m"] == 0.0
    assert s["expert_progress_m"] == pytest.approx(49.0)
    assert s["ego_progress"] == pytest.approx(2.0 / 49.0)
    assert (s["making_progress"], s["cls"], s["route_completion"]) == (0.0, 0.0, 0.0)
    # stuck for the whole 5 s while the expert drives
    assert s["stuck_s"] == pytest.approx(5.0)
    # the PDMS has no progress multiplier: (5 * 2/49 + 5 * 1 + 2 * 1) / 12
    assert s["pdms"] == pytest.approx((5 * 2 / 49 + 7) / 12)


def test_the_expert_scores_one():
    s = score_drive(drive(constant(0.0, -1.75, 10.0, 50)))
    expected = {
        "ego_progress": 1.0,
        "making_progress": 1.0,
        "no_at_fault_collisions": 1.0,
        "cls": 1.0,
        "pdms": 1.0,
    }
    assert {k: s[k] for k in expected} == pytest.approx(expected)
    assert (s["route_completion"], s["stuck_s"], s["wrong_exit"], s["collisions_all"]) == (1.0, 0.0, 0.0, 0.0)


def test_half_the_expert_progress():
    # ego 5 m/s, expert 10 m/s over 49 steps: 24.5 / 49 = 0.5; MP 1; CLS = (5 * 0.5 + 5 + 2) / 12
    s = score_drive(drive(constant(0.0, -1.75, 5.0, 50), expert=constant(0.0, -1.75, 10.0, 50)))
    assert s["ego_progress"] == pytest.approx(0.5)
    assert s["route_completion"] == pytest.approx(0.5)
    assert s["making_progress"] == 1.0
    assert s["cls"] == pytest.approx(9.5 / 12)


def test_progress_off_the_route_is_not_counted():
    # the ego drives 49 m along a line 20 m north of the route (farther than 6 m from it)
    d = drive(constant(0.0, 20.0, 10.0, 50), expert=constant(0.0, -1.75, 10.0, 50))
    assert score_drive(d)["ego_progress_m"] == 0.0


def test_a_standing_expert_gives_full_progress():
    # both still: EP = max(0, 2) / max(0, 2) = 1; nothing to complete
    s = score_drive(drive(constant(0.0, -1.75, 0.0, 30)))
    assert (s["ego_progress"], s["route_completion"], s["making_progress"]) == (1.0, 1.0, 1.0)


# ---------------------------------------------------------------- time to collision


def test_ttc_closing_on_a_stopped_car():
    # 10 m/s towards a parked car 5 m (bumper to bumper) ahead: TTC 5 / 10 = 0.5 s <= 0.95 s
    near = drive(constant(0.0, -1.75, 10.0, 4), car(constant(2.042 + 5.0 + 2.25, -1.75, 0.0, 4)))
    assert ttc_of(near)[0] == pytest.approx(0.5)
    assert score_drive(near)["time_to_collision_within_bound"] == 0.0
    # from 50 m: 19 m driven in 20 steps, 31 m left: no overlap within the 2.9 s projected
    far = drive(constant(0.0, -1.75, 10.0, 20), car(constant(2.042 + 50.0 + 2.25, -1.75, 0.0, 20)))
    assert np.isinf(ttc_of(far)).all()
    assert score_drive(far)["time_to_collision_within_bound"] == 1.0


def test_ttc_ignores_agents_behind_and_a_standing_ego():
    # a faster car closing from behind is not the ego's TTC
    behind = drive(constant(0.0, -1.75, 5.0, 10), car(constant(-8.0, -1.75, 10.0, 10)))
    assert np.isinf(ttc_of(behind)).all()
    # a standing ego has no TTC, even with a car 3 m ahead
    still = drive(constant(0.0, -1.75, 0.0, 10), car(constant(2.042 + 3.0 + 2.25, -1.75, 0.0, 10)))
    assert np.isinf(ttc_of(still)).all()


def test_ttc_counts_agents_beside_only_while_spanning_lanes():
    # a car 3 m ahead and 4.5 m to the right (bearing 56 deg: neither ahead, < 30, nor behind)
    # drives north at 3 m/s across the ego's path; its front (y + 2.25) reaches the ego's right
    # side (ego y - 0.925) after (4.5 - 2.25 - 0.925) / 3 = 0.442 s: the 0.5 s projection
    def beside(ego_y: float) -> Drive:
        crossing = car(constant(3.0, ego_y - 4.5, 3.0, 3, yaw=math.pi / 2))
        return drive(constant(0.0, ego_y, 5.0, 3), crossing)

    spanning = beside(-3.5)  # corners at y -2.575 (lane 0) and -4.425 (lane 2)
    assert ego_lanes(spanning).spans_lanes.all()
    assert ttc_of(spanning)[0] == pytest.approx(0.5)
    in_lane = beside(-1.75)
    assert not ego_lanes(in_lane).spans_lanes.any()
    assert np.isinf(ttc_of(in_lane)).all()


def test_ttc_is_zero_at_an_at_fault_collision():
    d = drive(constant(0.0, -1.75, 5.0, 40), car(constant(15.0, -1.75, 0.0, 40)))
    ttc = ttc_of(d)
    assert ttc[22] == 0.0  # the collision's first step (see test_front_into_stopped_car_is_at_fault)
    assert np.isinf(ttc[23:]).all()  # the collided car is left out afterwards


# ---------------------------------------------------------------- comfort


def test_hard_braking_is_uncomfortable():
    # constant -5 m/s^2 from 15 m/s: the speed is linear, every smoothed acceleration -5, jerk 0
    hard = drive(from_speeds(0.0, -1.75, 15.0 - 5.0 * DT * np.arange(25)))
    checks = comfort_checks(hard, CFG)
    assert not checks["lon_accel"]
    assert all(v for k, v in checks.items() if k != "lon_accel")
    assert score_drive(hard)["ego_is_comfortable"] == 0.0
    gentle = drive(from_speeds(0.0, -1.75, 15.0 - 1.0 * DT * np.arange(25)))
    assert all(comfort_checks(gentle, CFG).values())


def test_accelerations_are_smoothed_as_nuplan():
    # the speed steps up by 0.6 m/s between steps 20 and 21: the central differences give 3.0 m/s^2
    # (> 2.4) at steps 20 and 21, but nuPlan's Savitzky-Golay smoothing (window 8, order 2: its
    # weights -0.094 0.094 0.219 0.281 0.281 0.219 0.094 -0.094, two adjacent ones summing to at
    # most 0.5625) brings that below 3.0 x 0.5625 = 1.69 m/s^2; the jerks stay near 2 m/s^3
    speed = np.where(np.arange(40) <= 20, 10.0, 10.6)
    assert all(comfort_checks(drive(from_speeds(0.0, -1.75, speed)), CFG).values())


def speeds_from_accel(accel: np.ndarray, v0: float) -> np.ndarray:
    return v0 + np.concatenate([[0.0], np.cumsum(accel[:-1] * DT)])


def test_jerk_bound():
    # the longitudinal acceleration steps from +2.3 to -4.0 m/s^2 (both within bounds): the
    # derivative over nuPlan's 15-sample window of a step of height h is about h per second
    # (the slope sum(k y_k) / sum(k^2) = h * 28 / 280 per 0.1 s step): 6.3 > 4.13 m/s^3
    speed = speeds_from_accel(np.where(np.arange(40) < 20, 2.3, -4.0), 20.0)
    assert not comfort_checks(drive(from_speeds(0.0, -1.75, speed)), CFG)["lon_jerk"]
    # a step of 2 m/s^2 gives about 2 m/s^3: within every bound
    speed = speeds_from_accel(np.where(np.arange(40) < 20, 0.0, -2.0), 20.0)
    assert all(comfort_checks(drive(from_speeds(0.0, -1.75, speed)), CFG).values())


@pytest.mark.parametrize(("rate", "ok"), [(1.2, False), (0.8, True)])
def test_yaw_rate_bound(rate, ok):
    # a constant yaw rate at 2 m/s (lateral acceleration 2 x rate < 4.89 m/s^2, yaw acceleration 0)
    steps = 30
    yaw = rate * DT * np.arange(steps)
    xy = np.stack([np.cos(yaw), np.sin(yaw)], 1)  # the positions do not enter comfort
    checks = comfort_checks(drive((xy, yaw, np.full(steps, 2.0))), CFG)
    assert checks["yaw_rate"] is ok
    assert all(v for k, v in checks.items() if k != "yaw_rate")


def test_comfort_needs_enough_steps():
    with pytest.raises(ValueError, match="at least 4 steps"):
        comfort_checks(drive(constant(0.0, -1.75, 5.0, 3)), CFG)


# ---------------------------------------------------------------- scores and aggregate


def test_score_formulas():
    s = {
        "no_at_fault_collisions": 0.5,
        "drivable_area_compliance": 1.0,
        "driving_direction_compliance": 0.5,
        "making_progress": 1.0,
        "ego_progress": 0.8,
        "time_to_collision_within_bound": 0.0,
        "ego_is_comfortable": 1.0,
    }
    # CLS = 0.5 * 1 * 0.5 * 1 * (5 * 0.8 + 5 * 0 + 2 * 1) / 12 = 0.25 * 6 / 12
    assert closed_loop_score(s, CFG) == pytest.approx(0.125)
    # PDMS = 0.5 * 1 * (5 * 0 + 5 * 0.8 + 2 * 1) / 12
    assert pdm_score(s, CFG) == pytest.approx(0.25)


def test_aggregate():
    rows = [{"cls": 1.0, "collisions": 0.0}, {"cls": 0.0, "collisions": 1.0}, {"cls": 0.5, "collisions": 2.0}]
    # cls: mean 0.5, population std sqrt((0.25 + 0.25 + 0) / 3); collisions: mean 1, std sqrt(2/3)
    expected = {
        "cls": 0.5,
        "cls_std": math.sqrt(1 / 6),
        "collisions": 1.0,
        "collisions_std": math.sqrt(2 / 3),
    }
    assert aggregate(rows) == pytest.approx(expected)
    assert aggregate(rows[:1])["cls_std"] == 0.0
    with pytest.raises(ValueError, match="at least one row"):
        aggregate([])
    with pytest.raises(ValueError, match="keys"):
        aggregate([{"cls": 1.0}, {"pdms": 1.0}])


# ---------------------------------------------------------------- wrong exit


def along(path: np.ndarray, start: float, length: float, speed: float = 5.0) -> tuple[np.ndarray, ...]:
    """A track at ``speed`` along the polyline ``path`` from arc length ``start`` over ``length`` m."""
    s = start + np.arange(0.0, length, speed * DT)
    yaw = np.interp(s, arc_length(path), np.unwrap(headings(path)))
    return interpolate_at(path, s), yaw, np.full(len(s), speed)


RIGHT_TURN = np.concatenate([JUNCTION.lanes[0], JUNCTION.lanes[2][1:], JUNCTION.lanes[4][1:]])


@pytest.mark.parametrize(("into_exit", "wrong"), [(20.0, 1.0), (5.0, 0.0)])
def test_wrong_exit(into_exit, wrong):
    # the route goes straight on; the ego takes the right-turn connector (a quarter circle of
    # 8 m: 4 pi = 12.57 m) from 20 m before the junction and drives `into_exit` m down road C
    # (not on the route): a wrong exit from 10 m on
    ego = along(RIGHT_TURN, 40.0, 20.0 + 4.0 * math.pi + into_exit)
    expert = along(STRAIGHT_ROUTE.polyline, 40.0, len(ego[0]) * 0.5)
    s = score_drive(drive(ego, expert=expert, m=JUNCTION, route=STRAIGHT_ROUTE))
    assert s["wrong_exit"] == wrong


def test_no_wrong_exit_on_the_route():
    ego = along(STRAIGHT_ROUTE.polyline, 40.0, 60.0)
    assert score_drive(drive(ego, m=JUNCTION, route=STRAIGHT_ROUTE))["wrong_exit"] == 0.0
    # 30 m on road C, off the route, but not entered from a junction connector: no exit taken
    road_c = along(JUNCTION.lanes[4], 5.0, 30.0)
    assert score_drive(drive(road_c, m=JUNCTION, route=STRAIGHT_ROUTE))["wrong_exit"] == 0.0


# ---------------------------------------------------------------- inputs


def test_bad_inputs():
    xy, yaw, speed = constant(0.0, -1.75, 5.0, 10)
    with pytest.raises(ValueError, match="ego_yaw"):
        Drive(xy, yaw[:-1], speed, agents(10), ROAD, ROUTE, xy, yaw)
    with pytest.raises(ValueError, match="T >= 2"):
        Drive(xy[:1], yaw[:1], speed[:1], agents(1), ROAD, ROUTE, xy[:1], yaw[:1])
    with pytest.raises(ValueError, match="non-finite"):
        Drive(np.where(xy > 1, np.nan, xy), yaw, speed, agents(10), ROAD, ROUTE, xy, yaw)
    with pytest.raises(ValueError, match="ego_speed must be >= 0"):
        Drive(xy, yaw, -speed, agents(10), ROAD, ROUTE, xy, yaw)
    with pytest.raises(ValueError, match="agents"):
        Drive(xy, yaw, speed, agents(9), ROAD, ROUTE, xy, yaw)
    with pytest.raises(ValueError, match="ttc_step_s < ttc_horizon_s"):
        ClosedLoopMetricConfig(ttc_horizon_s=0.05)
    with pytest.raises(ValueError, match="direction_compliance_m"):
        ClosedLoopMetricConfig(direction_compliance_m=7.0)
    with pytest.raises(ValueError, match="drivable_tolerance_m"):
        ClosedLoopMetricConfig(drivable_tolerance_m=-0.1)


def test_a_procedural_expert_scores_one():
    # the expert's own drive through a generated town, among its traffic, tops every score
    scn = generate_scenario(2000000)
    e = scn.ego
    d = Drive(e.xy, e.yaw, np.hypot(*e.vel.T), scn.agents, scn.map, scn.route, e.xy, e.yaw, scn.dt)
    s = score_drive(d)
    assert (s["cls"], s["pdms"], s["collisions_all"], s["wrong_exit"], s["offroad_share"]) == (
        1.0,
        1.0,
        0.0,
        0.0,
        0.0,
    )
