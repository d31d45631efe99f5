"""ntt.sim.vehicle (kinematic bicycle), ntt.sim.reference (plan -> reference) and ntt.sim.tracker
(nuPlan's LQR, the perfect tracker), on hand-worked cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ntt.frames import to_ego, wrap_angle
from ntt.sim.reference import Reference, reference_from_plan
from ntt.sim.tracker import TRACKERS, LQRConfig, LQRTracker, PerfectTracker, reference_profiles
from ntt.sim.vehicle import BicycleParams, VehicleState, centre_xy, propagate, rear_axle_xy

DT = 0.1
NO_LAG = BicycleParams(accel_time_constant=0.0, steer_time_constant=0.0)
PARAMS = BicycleParams()
OFFSET = PARAMS.rear_axle_offset


def state(xy, yaw, speed, steer=None) -> VehicleState:
    return VehicleState.from_poses(
        np.asarray(xy, float), np.asarray(yaw, float), np.asarray(speed, float), steer
    )


def drive(st: VehicleState, accel, rate, steps: int, params=NO_LAG) -> list[VehicleState]:
    out = [st]
    for _ in range(steps):
        out.append(
            propagate(out[-1], np.full(st.num_routes, accel), np.full(st.num_routes, rate), DT, params)
        )
    return out


# --- the bicycle model --------------------------------------------------------------------------


def test_box_centre_and_rear_axle_convert_along_the_heading():
    xy, yaw = np.array([[10.0, 5.0]]), np.array([np.pi / 2])
    np.testing.assert_allclose(rear_axle_xy(xy, yaw, 1.5), [[10.0, 3.5]], atol=1e-12)
    np.testing.assert_allclose(centre_xy(rear_axle_xy(xy, yaw, 1.5), yaw, 1.5), xy, atol=1e-12)


def test_zero_steer_constant_accel_moves_v_t_plus_half_a_t2_within_euler_error():
    v0, a, yaw, n = 5.0, 2.0, 0.3, 20
    states = drive(state([[1.0, 2.0]], [yaw], [v0]), a, 0.0, n)
    k = np.arange(n + 1)
    s = np.array([((x.xy[0] - [1.0, 2.0]) @ [math.cos(yaw), math.sin(yaw)]) for x in states])
    lateral = np.array([((x.xy[0] - [1.0, 2.0]) @ [-math.sin(yaw), math.cos(yaw)]) for x in states])
    # Forward Euler moves with the speed at the start of each step: s_n = v0 n dt + a dt^2 n (n - 1) / 2,
    # behind the exact v0 t + a t^2 / 2 by a dt t / 2 (0.2 m after 2 s).
    np.testing.assert_allclose(s, v0 * k * DT + a * DT**2 * k * (k - 1) / 2, atol=1e-9)
    t = k * DT
    np.testing.assert_allclose(v0 * t + a * t**2 / 2 - s, a * DT * t / 2, atol=1e-9)
    np.testing.assert_allclose(lateral, 0.0, atol=1e-12)
    np.testing.assert_allclose([x.speed[0] for x in states], v0 + a * t, atol=1e-12)
    np.testing.assert_allclose([x.yaw[0] for x in states], yaw, atol=1e-12)
    assert states[-1].accel[0] == pytest.approx(a)


def test_constant_steer_drives_a_circle_of_radius_wheelbase_over_tan_steer_about_the_rear_axle():
    steer, v, yaw0 = 0.2, 5.0, 0.4
    radius = NO_LAG.wheelbase / math.tan(steer)  # 12.77 m
    phi = v * DT / radius  # heading change per step (rad)
    states = drive(state([[3.0, -1.0]], [yaw0], [v], steer=[steer]), 0.0, 0.0, 200)
    rear = np.array([rear_axle_xy(x.xy, x.yaw, OFFSET)[0] for x in states])
    np.testing.assert_allclose(np.diff(np.unwrap([x.yaw[0] for x in states])), phi, atol=1e-12)
    assert states[-1].yaw_rate[0] == pytest.approx(v * math.tan(steer) / NO_LAG.wheelbase)
    # Euler's rear-axle points are the vertices of chords v dt turning by phi: a circle of radius
    # rho = v dt / (2 sin(phi / 2)) about p0 + rho n(yaw0 - phi / 2) (n: the left normal) ...
    rho = v * DT / (2 * math.sin(phi / 2))
    centre = rear[0] + rho * np.array([-math.sin(yaw0 - phi / 2), math.cos(yaw0 - phi / 2)])
    np.testing.assert_allclose(np.linalg.norm(rear - centre, axis=1), rho, atol=1e-9)
    # ... which is the nominal circle (radius L / tan(steer) about p0 + R n(yaw0)) within Euler's
    # error, the centre displaced by about R phi / 2 (0.25 m here).
    nominal = rear[0] + radius * np.array([-math.sin(yaw0), math.cos(yaw0)])
    deviation = np.abs(np.linalg.norm(rear - nominal, axis=1) - radius)
    assert deviation.max() <= radius * phi / 2 + radius * phi**2
    assert deviation.max() > radius * phi / 4  # the bound is not vacuous


def test_commands_and_states_are_clipped_to_the_limits():
    p = NO_LAG
    up = propagate(state([[0, 0]], [0], [10.0]), np.array([100.0]), np.array([50.0]), DT, p)
    assert up.speed[0] == pytest.approx(10.0 + p.max_accel * DT)
    assert up.steer[0] == pytest.approx(p.max_steer_rate * DT)
    down = propagate(state([[0, 0]], [0], [10.0]), np.array([-100.0]), np.array([-50.0]), DT, p)
    assert down.speed[0] == pytest.approx(10.0 - p.max_decel * DT)
    assert down.steer[0] == pytest.approx(-p.max_steer_rate * DT)
    near_max = propagate(state([[0, 0]], [0], [1.0], steer=[p.max_steer - 0.01]), 0.0, 1.0, DT, p)
    assert near_max.steer[0] == pytest.approx(p.max_steer)
    fast = propagate(state([[0, 0]], [0], [p.max_speed - 0.1]), 3.0, 0.0, DT, p)
    assert fast.speed[0] == pytest.approx(p.max_speed)
    # Braking to a stop: the speed stops at 0 (no reversing); the realised acceleration says so.
    stopped = drive(state([[0, 0]], [0], [0.3]), -8.0, 0.0, 3, p)
    assert [x.speed[0] for x in stopped] == pytest.approx([0.3, 0.0, 0.0, 0.0])
    assert [x.accel[0] for x in stopped[1:]] == pytest.approx([-3.0, 0.0, 0.0])
    assert stopped[-1].xy[0, 0] == pytest.approx(0.3 * DT)  # moved during the first step only


def test_nuplan_first_order_lag_on_acceleration_and_steering():
    # tau_a = 0.2 s: a = a_prev + 0.1 / 0.3 (a_cmd - a_prev); tau_s = 0.05 s: rate x 0.1 / 0.15.
    st = propagate(state([[0, 0]], [0], [0.0]), np.array([3.0]), np.array([0.6]), DT, PARAMS)
    assert st.accel[0] == pytest.approx(1.0)
    assert st.speed[0] == pytest.approx(0.1)
    assert st.steer[0] == pytest.approx(0.6 * DT * 2 / 3)
    st = propagate(st, np.array([3.0]), np.array([0.0]), DT, PARAMS)
    assert st.accel[0] == pytest.approx(1.0 + (3.0 - 1.0) / 3)


def test_bad_vehicle_input_raises():
    with pytest.raises(ValueError, match="dt"):
        propagate(state([[0, 0]], [0], [1.0]), 0.0, 0.0, 0.0, PARAMS)
    with pytest.raises(ValueError, match="speed"):
        state([[0, 0]], [0], [-1.0])
    with pytest.raises(ValueError, match="yaw"):
        VehicleState.from_poses(np.zeros((2, 2)), np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="wheelbase"):
        BicycleParams(wheelbase=0.0)
    with pytest.raises(ValueError, match="max_steer"):
        BicycleParams(max_steer=2.0)


# --- plan -> reference --------------------------------------------------------------------------


def test_reference_starts_at_the_state_and_passes_the_waypoints_in_the_global_frame():
    # Route 0: at (10, -5) facing north (yaw pi/2): ego (x, y) -> global (10 - y, -5 + x).
    # Route 1: at the origin facing east, the same plan.
    plan = np.array([[3.5, 0.4], [7.0, 1.2], [10.0, 2.5], [12.5, 4.0], [14.5, 5.5], [16.0, 7.0]])
    st = state([[10.0, -5.0], [0.0, 0.0]], [np.pi / 2, 0.0], [7.0, 7.0])
    ref = reference_from_plan(st, np.stack([plan, plan]))
    assert ref.xy.shape == (2, 31, 2) and ref.dt == DT
    np.testing.assert_array_equal(ref.xy[:, 0], st.xy)
    expected = np.stack([10.0 - plan[:, 1], -5.0 + plan[:, 0]], axis=1)
    np.testing.assert_allclose(ref.xy[0, 5::5], expected, atol=1e-12)
    np.testing.assert_allclose(ref.xy[1, 5::5], plan, atol=1e-12)
    np.testing.assert_allclose(wrap_angle(ref.yaw[0] - ref.yaw[1]), np.pi / 2, atol=1e-12)


def test_the_reference_heading_starts_along_the_plan():
    # A straight plan 0.3 rad left of the heading: the reference points along it from index 0 on.
    direction = np.array([math.cos(0.3), math.sin(0.3)])
    plan = (np.arange(1, 7)[:, None] * 4.0 * direction)[None]
    ref = reference_from_plan(state([[0.0, 0.0]], [1.0], [8.0]), plan)
    np.testing.assert_allclose(ref.yaw, 1.3, atol=1e-12)
    np.testing.assert_allclose(ref.speed, 8.0, atol=1e-9)


def test_a_straight_constant_speed_plan_gives_a_straight_constant_speed_reference():
    plan = np.stack([np.arange(1, 7) * 4.0, np.zeros(6)], axis=1)[None]  # 8 m/s straight ahead
    ref = reference_from_plan(state([[2.0, 3.0]], [math.pi], [8.0]), plan)
    np.testing.assert_allclose(ref.xy[0, :, 0], 2.0 - 0.8 * np.arange(31), atol=1e-9)
    np.testing.assert_allclose(ref.xy[0, :, 1], 3.0, atol=1e-9)
    np.testing.assert_allclose(wrap_angle(ref.yaw[0] - math.pi), 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.speed, 8.0, atol=1e-9)


def test_on_a_circle_the_reference_heading_is_the_bicycles_not_the_box_centres_tangent():
    # Box centre on a 20 m circle (ccw about the origin) at 8 m/s: a kinematic bicycle's rear axle
    # runs on the circle of radius sqrt(20^2 - offset^2) with steering angle atan(L / that), its
    # heading trails the centre's tangent by the slip angle asin(offset / 20) (0.0647 rad), its
    # longitudinal speed is 8 cos(slip).
    radius, slip = 20.0, math.asin(OFFSET / 20.0)
    steer = math.atan(PARAMS.wheelbase / math.sqrt(radius**2 - OFFSET**2))
    theta = 8.0 * 0.5 * np.arange(7) / radius
    waypoints = radius * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    st = state(waypoints[:1], [np.pi / 2 - slip], [8.0], steer=[steer])
    ref = reference_from_plan(st, to_ego(waypoints[1:], waypoints[0], np.pi / 2 - slip)[None])
    angle = np.arctan2(ref.xy[0, :, 1], ref.xy[0, :, 0])
    np.testing.assert_allclose(np.linalg.norm(ref.xy[0], axis=1), radius, atol=5e-4)
    np.testing.assert_allclose(wrap_angle(ref.yaw[0] - (angle + np.pi / 2 - slip)), 0.0, atol=5e-3)
    np.testing.assert_allclose(ref.speed[0], 8.0 * math.cos(slip), atol=0.03)


def test_a_standing_or_jittering_plan_keeps_the_yaw():
    rng = np.random.default_rng(0)
    plans = np.stack([np.zeros((6, 2)), rng.uniform(-0.15, 0.15, (6, 2))])  # jitter < 0.5 m a step
    st = state([[1.0, 1.0], [1.0, 1.0]], [0.7, 0.7], [0.0, 0.0])
    ref = reference_from_plan(st, plans)
    np.testing.assert_allclose(ref.yaw, 0.7, atol=1e-12)
    np.testing.assert_allclose(ref.xy[0], 1.0, atol=1e-12)
    np.testing.assert_allclose(ref.speed[0], 0.0, atol=1e-12)


def test_a_plan_that_stops_never_reverses_and_keeps_its_last_heading():
    # 0.8 rad left of the heading, decelerating to a stop 8 m out, then standing.
    s = np.array([3.5, 6.0, 7.5, 8.0, 8.0, 8.0])
    plan = (s[:, None] * np.array([math.cos(0.8), math.sin(0.8)]))[None]
    ref = reference_from_plan(state([[0, 0]], [0.0], [8.0]), plan)
    along = ref.xy[0] @ [math.cos(0.8), math.sin(0.8)]
    assert np.all(np.diff(along) >= -1e-12)
    assert along[-1] == pytest.approx(8.0)
    assert np.all(ref.speed >= 0) and ref.speed[0, -6:] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(ref.yaw, 0.8, atol=1e-12)  # along the plan, held once it stands


def test_a_launch_from_rest_moves_forward_along_the_heading():
    # 2 m/s^2 from rest along x: s = t^2 at the waypoints; the first 0.25 m segment holds the yaw.
    plan = np.stack([(0.5 * np.arange(1, 7)) ** 2, np.zeros(6)], axis=1)[None]
    ref = reference_from_plan(state([[0.0, 0.0]], [0.0], [0.0]), plan)
    assert np.all(np.diff(ref.xy[0, :, 0]) >= 0)
    np.testing.assert_allclose(ref.xy[0, :, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.yaw, 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.speed[0, 5::5], 2.0 * 0.5 * np.arange(1, 7), atol=0.3)


def test_a_plan_that_points_back_does_not_turn_the_car_round():
    # the ego (yaw 0.5 rad) has overshot a logged future: its first two waypoints lie behind it
    plan = np.array([[[-0.9, 0.0], [-0.3, 0.0], [0.8, 0.0], [2.3, 0.0], [4.3, 0.0], [6.8, 0.0]]])
    ref = reference_from_plan(state([[3.0, 4.0]], [0.5], [1.5]), plan)
    assert np.abs(wrap_angle(ref.yaw - 0.5)).max() < 1e-6  # every pose faces the current heading
    assert ref.speed.min() >= 0.0
    # the same plan tracked for 3 s: the ego waits, then drives on along its heading
    tracker, st = LQRTracker(PARAMS), state([[3.0, 4.0]], [0.5], [1.5])
    for k in range(30):
        st = tracker.step(st, ref, k * DT, DT)
    assert abs(float(wrap_angle(st.yaw[0] - 0.5))) < 0.01
    forward = (st.xy[0] - [3.0, 4.0]) @ np.array([np.cos(0.5), np.sin(0.5)])
    assert forward > 3.0


def test_reference_at_interpolates_and_holds_the_last_pose_at_speed_0_past_the_end():
    ref = Reference(
        np.array([[[0, 0], [1, 0], [2, 1]]], float), np.array([[0.0, 0.2, 0.4]]), np.ones((1, 3)), DT
    )
    xy, yaw, speed = ref.at(0.05)
    np.testing.assert_allclose(xy, [[0.5, 0.0]])
    np.testing.assert_allclose(yaw, [0.1])
    np.testing.assert_allclose(speed, [1.0])
    xy, yaw, speed = ref.at(1.0)
    np.testing.assert_allclose(xy, [[2.0, 1.0]])
    np.testing.assert_allclose(yaw, [0.4])
    np.testing.assert_allclose(speed, [0.0])


def test_bad_plans_raise():
    st = state([[0, 0]], [0.0], [1.0])
    with pytest.raises(ValueError, match="plan must be"):
        reference_from_plan(st, np.zeros((2, 6, 2)))
    with pytest.raises(ValueError, match="multiple"):
        reference_from_plan(st, np.zeros((1, 6, 2)), plan_dt=0.25, dt=0.1)
    with pytest.raises(ValueError, match="non-finite"):
        reference_from_plan(st, np.full((1, 6, 2), np.nan))


# --- trackers -----------------------------------------------------------------------------------


def line_reference(routes: int, speed: float, steps: int = 301) -> Reference:
    """Along +x through the origin at ``speed`` (box centre = rear axle line)."""
    x = speed * DT * np.arange(steps)
    xy = np.stack([x, np.zeros(steps)], axis=-1)
    return Reference(
        np.repeat(xy[None], routes, 0), np.zeros((routes, steps)), np.full((routes, steps), speed), DT
    )


def circle_pose(t, radius=20.0, speed=8.0, sign=1.0):
    """A kinematic bicycle's consistent pose on a circle about the origin, box centre at ``radius``
    m moving at ``speed`` m/s, ccw (sign 1) or cw (-1): rear axle on the circle of radius
    sqrt(radius^2 - offset^2), heading its tangent. Returns xy (..., 2), yaw (...), longitudinal speed."""
    rear_radius = math.sqrt(radius**2 - OFFSET**2)
    theta = speed * np.asarray(t, float) / radius
    rear = rear_radius * np.stack([np.cos(theta), sign * np.sin(theta)], axis=-1)
    yaw = sign * (theta + np.pi / 2)
    return centre_xy(rear, yaw, OFFSET), yaw, speed * rear_radius / radius


def circle_steer(radius=20.0) -> float:
    return math.atan(PARAMS.wheelbase / math.sqrt(radius**2 - OFFSET**2))


def run(tracker, st: VehicleState, ref: Reference, steps: int) -> list[VehicleState]:
    out = [st]
    for i in range(steps):
        out.append(tracker.step(out[-1], ref, i * DT, DT))
    return out


def test_reference_profiles_recover_speed_and_curvature_of_euler_poses():
    # Poses of nuPlan's fit model: p_{k+1} = p_k + v dt (cos, sin)(yaw_k), yaw_{k+1} = yaw_k + v kappa dt.
    v, kappa, n = 5.0, 0.1, 31
    yaw = 0.3 + v * kappa * DT * np.arange(n)
    steps = v * DT * np.stack([np.cos(yaw[:-1]), np.sin(yaw[:-1])], axis=-1)
    xy = np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    poses = np.concatenate([xy, yaw[:, None]], axis=1)[None]
    velocity, curvature = reference_profiles(poses, DT, 1e-4, 1e-2)
    assert velocity.shape == curvature.shape == (1, n - 1)
    np.testing.assert_allclose(velocity, v, atol=1e-9)
    np.testing.assert_allclose(curvature, kappa, atol=1e-6)


def test_lqr_pulls_onto_a_straight_line_without_large_overshoot():
    # 8 m/s along y = 0; routes: 1 m left, 1 m right (the mirror image), 0.2 rad heading error.
    st = state([[0.0, 1.0], [0.0, -1.0], [0.0, 0.0]], [0.0, 0.0, 0.2], [8.0, 8.0, 8.0])
    states = run(LQRTracker(PARAMS), st, line_reference(3, 8.0), 150)
    y = np.array([x.xy[:, 1] for x in states])  # (T, 3)
    t = np.arange(len(states)) * DT
    np.testing.assert_allclose(y[:, 1], -y[:, 0], atol=1e-9)
    assert y[:, 0].min() > -0.3  # overshoot of the 1 m offset: 0.28 m (nuPlan's lateral weight: 0.165 m)
    assert np.abs(y[t >= 5.0, 0]).max() < 0.1  # within 0.1 m after 5 s = 40 m (4.5 s)
    assert y[:, 2].max() < 0.85 and y[:, 2].min() > -0.45  # heading error: out 0.76 m, back 0.40 m
    assert np.abs(y[t >= 7.0, 2]).max() < 0.1
    np.testing.assert_allclose(states[-1].speed, 8.0, atol=0.01)
    np.testing.assert_allclose(states[-1].yaw, 0.0, atol=0.01)


def test_lqr_follows_a_20_m_circle_at_8_m_s():
    # Route 0 starts with the circle's steering angle, route 1 with a straight wheel.
    xy, yaw, speed = circle_pose(DT * np.arange(301))
    ref = Reference(np.stack([xy, xy]), np.stack([yaw, yaw]), np.full((2, 301), speed), DT)
    st = state(np.stack([xy[0], xy[0]]), [yaw[0], yaw[0]], [speed, speed], steer=[circle_steer(), 0.0])
    states = run(LQRTracker(PARAMS), st, ref, 250)
    error = np.array([np.linalg.norm(x.xy, axis=1) - 20.0 for x in states])  # (T, 2) m, + outside
    t = np.arange(len(states)) * DT
    assert np.abs(error[:, 0]).max() < 0.2  # the Euler drift's transient (0.14 m)
    assert np.abs(error[t >= 5.0, 0]).max() < 0.07  # 0.060 m
    assert np.sqrt(np.mean(error[t >= 5.0, 0] ** 2)) < 0.03  # 0.022 m
    assert error[:, 1].max() < 0.9  # from a straight wheel it first runs wide (0.80 m) ...
    assert np.abs(error[t >= 10.0, 1]).max() < 0.1  # ... then settles
    assert np.all(np.abs(np.array([x.steer for x in states])) <= PARAMS.max_steer)


def test_lqr_brings_a_decelerating_reference_to_a_stop_near_its_end():
    # 8 m/s braking at 2 m/s^2: stops 16 m on at 4 s, then stands.
    t = DT * np.arange(101)
    x = np.where(t < 4.0, 8 * t - t**2, 16.0)
    ref = Reference(np.stack([x, 0 * x], -1)[None], np.zeros((1, 101)), np.maximum(8 - 2 * t, 0)[None], DT)
    states = run(LQRTracker(PARAMS), state([[0.0, 0.0]], [0.0], [8.0]), ref, 100)
    xs = np.array([s.xy[0, 0] for s in states])
    assert np.all(np.diff(xs) >= 0)  # never reverses
    assert states[-1].speed[0] < 0.05
    # nuPlan's LQR tracks the speed 1 s ahead, not the position, and creeps to a stop under its P
    # controller: it stops 1.9 m late.
    assert 16.0 <= xs[-1] < 18.5


def test_lqr_commands_stay_within_the_vehicle_limits():
    p = BicycleParams(max_steer=0.3, max_steer_rate=0.3, max_accel=1.5, max_decel=3.0)
    # Route 0: the line is 5 m to the left; route 1: from rest to 20 m/s; route 2: 15 m/s towards a
    # reference standing 10 m ahead.
    n = 101
    line = np.stack([10.0 * DT * np.arange(n), np.full(n, 5.0)], -1)
    launch = np.stack([20.0 * DT * np.arange(n), np.zeros(n)], -1)
    stand = np.tile([10.0, 0.0], (n, 1))
    speed = np.stack([np.full(n, 10.0), np.full(n, 20.0), np.zeros(n)])
    ref = Reference(np.stack([line, launch, stand]), np.zeros((3, n)), speed, DT)
    states = run(LQRTracker(p), state(np.zeros((3, 2)), np.zeros(3), [10.0, 0.0, 15.0]), ref, 80)
    steer = np.array([s.steer for s in states])
    accel = np.array([s.accel for s in states[1:]])
    gain = DT / (DT + p.steer_time_constant)  # nuPlan's steering lag scales the applied rate
    assert np.abs(steer).max() <= p.max_steer + 1e-12
    assert np.abs(np.diff(steer, axis=0)).max() <= p.max_steer_rate * gain * DT + 1e-12
    assert np.abs(np.diff(steer[:, 0])).max() == pytest.approx(p.max_steer_rate * gain * DT)  # binds
    assert accel.max() <= p.max_accel + 1e-9 and accel.max() > 0.95 * p.max_accel
    assert accel.min() >= -p.max_decel - 1e-9 and accel.min() < -0.95 * p.max_decel
    assert min(s.speed.min() for s in states) >= 0.0


def test_lqr_in_the_simulators_pattern_replanning_every_half_second_for_10_s():
    # The simulator's loop: every 0.5 s a plan of the true path's next 6 poses (0.5 s apart) in the
    # ego frame of the current state, then 5 tracker steps along it. Routes: the 20 m circle at
    # 8 m/s ccw, the same cw (the mirror image), a straight line at 12 m/s started 0.5 m off it.
    def truth(t):
        a, b = circle_pose(t, sign=1.0), circle_pose(t, sign=-1.0)
        line = np.stack([12.0 * np.asarray(t, float), np.zeros(np.shape(t))], -1)
        return np.stack([a[0], b[0], line]), np.stack([a[1], b[1], np.zeros(np.shape(t))])

    xy0, yaw0 = truth(0.0)
    st = state(xy0 + [[0, 0], [0, 0], [0, 0.5]], yaw0, [circle_pose(0)[2]] * 2 + [12.0])
    st = VehicleState.from_poses(st.xy, st.yaw, st.speed, steer=[circle_steer(), -circle_steer(), 0.0])
    tracker, states = LQRTracker(PARAMS), [st]
    for k in range(20):
        future = truth(0.5 * k + 0.5 * np.arange(1, 7))[0]  # (3, 6, 2)
        plan = np.stack([to_ego(future[r], st.xy[r], st.yaw[r]) for r in range(3)])
        ref = reference_from_plan(st, plan, params=PARAMS)
        for j in range(5):
            st = tracker.step(st, ref, j * DT, DT)
            states.append(st)
    xy = np.array([s.xy for s in states])  # (101, 3, 2)
    t = np.arange(len(states)) * DT
    radial = np.linalg.norm(xy[:, :2], axis=-1) - 20.0
    np.testing.assert_allclose(xy[:, 1, 1], -xy[:, 0, 1], atol=1e-9)  # mirror image
    assert np.abs(radial).max() < 0.2  # 0.18 m: the Euler drift's transient, as on a fixed reference
    assert np.sqrt(np.mean(radial[t >= 5.0] ** 2)) < 0.1  # 0.07 m
    assert np.abs(xy[t >= 5.0, 2, 1]).max() < 0.1
    end = truth(10.0)[0]
    np.testing.assert_allclose(np.linalg.norm(xy[-1] - end, axis=-1), 0.0, atol=1.0)  # kept pace


def test_perfect_tracker_lands_on_the_reference_exactly():
    plan = np.array([[[3.5, 0.4], [7.0, 1.2], [10.0, 2.5], [12.5, 4.0], [14.5, 5.5], [16.0, 7.0]]])
    st = state([[10.0, -5.0]], [1.0], [7.0])
    ref = reference_from_plan(st, plan)
    tracker = TRACKERS["perfect"](PARAMS)
    for i in range(5):
        new = tracker.step(st, ref, i * DT, DT)
        np.testing.assert_array_equal(new.xy, ref.xy[:, i + 1])
        np.testing.assert_array_equal(new.yaw, ref.yaw[:, i + 1])
        np.testing.assert_array_equal(new.speed, ref.speed[:, i + 1])
        np.testing.assert_allclose(new.accel, (ref.speed[:, i + 1] - st.speed) / DT)
        st = new
    beyond = tracker.step(st, ref, ref.duration, DT)
    np.testing.assert_array_equal(beyond.xy, ref.xy[:, -1])
    assert beyond.speed[0] == 0.0


def test_tracker_registry_and_bad_input():
    assert {"lqr": LQRTracker, "perfect": PerfectTracker} == TRACKERS
    assert LQRTracker(PARAMS).config == LQRConfig()  # nuPlan's lqr_tracker.yaml
    assert LQRTracker(PARAMS, tracking_horizon=5).config.tracking_horizon == 5
    with pytest.raises(ValueError, match="tracking_horizon"):
        LQRTracker(PARAMS, tracking_horizon=1)
    with pytest.raises(ValueError, match="r_lateral"):
        LQRTracker(PARAMS, r_lateral=0.0)
    with pytest.raises(ValueError, match="routes"):
        LQRTracker(PARAMS).step(state([[0, 0]], [0], [1.0]), line_reference(2, 1.0), 0.0, DT)
    with pytest.raises(ValueError, match="options"):
        PerfectTracker(PARAMS, q_lateral=(1, 1, 1))
