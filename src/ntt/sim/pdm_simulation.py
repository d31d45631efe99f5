"""PDM-Closed's simulation of its proposals (tuplan_garage ``simulation/pdm_simulator.py``): every
proposal tracked from the current state by the simulator's own LQR tracker and kinematic bicycle
(:mod:`ntt.sim.tracker`, :mod:`ntt.sim.vehicle`) over the proposal horizon, as the drive itself is.

The current state comes from the simulated ego's odometry (:func:`odometry_state`): the driver sees
the simulated track, not the simulator's internal state, so the acceleration and yaw rate are
those realised over the last step and the steering angle is the bicycle's for that yaw rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

import numpy as np

from ntt.frames import wrap_angle
from ntt.sim.observation import RouteObserver
from ntt.sim.pdm_scorer import EgoPoses
from ntt.sim.reference import Reference
from ntt.sim.simulator import MIN_CURVATURE_SPEED
from ntt.sim.tracker import LQRTracker
from ntt.sim.vehicle import BicycleParams, VehicleState


def odometry_state(
    observers: Sequence[RouteObserver], step: int, params: BicycleParams, dt: float
) -> VehicleState:
    """The simulated ego of each route at ``step`` as a VehicleState: pose and speed, the
    acceleration and yaw rate over the last step (0 at step 0), the steering angle of that yaw
    rate (0 below :data:`~ntt.sim.simulator.MIN_CURVATURE_SPEED`)."""
    prev = max(step - 1, 0)
    xy = np.stack([o.ego.xy[step] for o in observers]).astype(np.float64)
    yaw = np.array([o.ego.yaw[step] for o in observers], dtype=np.float64)
    speed = np.array([np.linalg.norm(o.ego.vel[step]) for o in observers])
    before = np.array([np.linalg.norm(o.ego.vel[prev]) for o in observers])
    yaw_rate = wrap_angle(yaw - np.array([o.ego.yaw[prev] for o in observers])) / dt
    curvature = np.where(speed > MIN_CURVATURE_SPEED, yaw_rate / np.maximum(speed, MIN_CURVATURE_SPEED), 0.0)
    steer = np.clip(np.arctan(params.wheelbase * curvature), -params.max_steer, params.max_steer)
    return VehicleState(xy, yaw, speed, (speed - before) / dt, steer, yaw_rate)


def simulate_proposals(
    state: VehicleState,
    xy: np.ndarray,
    yaw: np.ndarray,
    speed: np.ndarray,
    dt: float,
    params: BicycleParams,
    size: tuple[float, float],
) -> EgoPoses:
    """The proposals of R routes, poses ``xy`` (R, P, T, 2) m (global, box centre), ``yaw``
    (R, P, T) rad and ``speed`` (R, P, T) m/s ``dt`` s apart, each tracked from its route's
    ``state`` over the T - 1 steps; ``size`` the ego box (length, width) m."""
    num_routes, p, t = yaw.shape
    ref = Reference(xy.reshape(-1, t, 2), yaw.reshape(-1, t), speed.reshape(-1, t), dt)
    now = VehicleState(*(np.repeat(getattr(state, f.name), p, axis=0) for f in fields(VehicleState)))
    tracker = LQRTracker(params)
    out_xy, out_yaw, out_v = [now.xy], [now.yaw], [now.speed]
    for i in range(t - 1):
        now = tracker.step(now, ref, i * dt, dt)
        out_xy.append(now.xy)
        out_yaw.append(now.yaw)
        out_v.append(now.speed)
    shape = (num_routes, p, t)
    return EgoPoses(
        np.stack(out_xy, 1).reshape(*shape, 2),
        np.stack(out_yaw, 1).reshape(shape),
        np.stack(out_v, 1).reshape(shape),
        size[0],
        size[1],
    )
