"""The simulated ego: its parameters, its state over R routes and the kinematic bicycle model.

Follows nuPlan's ``KinematicBicycleModel`` (nuplan-devkit
``nuplan/planning/simulation/controller/motion_model/kinematic_bicycle.py``, batched as NAVSIM's
``BatchKinematicBicycleModel``): the rear axle is the point of reference, forward Euler at the
simulation step, the acceleration and the steering rate pass a first-order lag, the steering angle
is integrated from the steering rate. The state itself is referenced at the **box centre** (as every
Scenario track is); :func:`propagate` converts to the rear axle and back.

Deliberate differences from nuPlan: the commands are clipped to the vehicle's limits (nuPlan clips
only the steering angle), the speed is kept in ``[0, max_speed]`` (the ego does not reverse), and
``accel`` / ``yaw_rate`` are the values realised over the last step (nuPlan stores the commanded
acceleration and the yaw rate at the new steering angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ntt.frames import wrap_angle


@dataclass(frozen=True)
class BicycleParams:
    """The ego's kinematic parameters (defaults: nuScenes' ego, a Renault Zoe, 4.084 x 1.85 m).

    wheelbase            m, the Zoe's 2.588 m.
    rear_axle_offset     m, box centre -> rear axle along -heading. The box centre is taken midway
                         between the axles (equal overhangs of (4.084 - 2.588) / 2 = 0.748 m), an
                         approximation: nuPlan's Pacifica has its centre 0.47 wheelbases ahead of
                         the rear axle (1.461 / 3.089 m), close to the same ratio.
    max_steer            rad, |steering angle|: nuPlan's ``max_steering_angle`` pi / 3.
    max_steer_rate       rad/s, |steering rate| (nuPlan has no limit): about 860 deg/s at a 15:1
                         steering wheel, a fast human steer.
    max_accel            m/s^2, a small electric car's full-throttle launch (0 -> 50 km/h in 4.6 s).
    max_decel            m/s^2 (positive), an emergency stop on dry asphalt (about 0.8 g).
    max_speed            m/s, the Zoe's top speed (135 km/h).
    accel_time_constant  s, first-order lag of the acceleration (nuPlan's 0.2 s; 0 = none).
    steer_time_constant  s, first-order lag of the steering angle (nuPlan's 0.05 s; 0 = none).
    """

    wheelbase: float = 2.588
    rear_axle_offset: float = 1.294
    max_steer: float = math.pi / 3
    max_steer_rate: float = 1.0
    max_accel: float = 3.0
    max_decel: float = 8.0
    max_speed: float = 37.5
    accel_time_constant: float = 0.2
    steer_time_constant: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            allowed_zero = f.name in ("rear_axle_offset", "accel_time_constant", "steer_time_constant")
            if not math.isfinite(value) or value < 0 or (value == 0 and not allowed_zero):
                bound = ">= 0" if allowed_zero else "> 0"
                raise ValueError(f"BicycleParams.{f.name} must be {bound}, got {value}")
        if self.max_steer >= math.pi / 2:
            raise ValueError(f"BicycleParams.max_steer must be < pi / 2: {self.max_steer}")


def rear_axle_xy(xy: np.ndarray, yaw: np.ndarray, offset: float) -> np.ndarray:
    """Box centres (..., 2) with headings (...) -> rear-axle centres (..., 2), ``offset`` m behind."""
    return xy - offset * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


def centre_xy(rear_xy: np.ndarray, yaw: np.ndarray, offset: float) -> np.ndarray:
    """Rear-axle centres (..., 2) -> box centres (..., 2); the inverse of :func:`rear_axle_xy`."""
    return rear_xy + offset * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


@dataclass
class VehicleState:
    """The ego over R routes, global frame, box centre.

    xy        (R, 2) m, box centre         yaw       (R,) rad
    speed     (R,) m/s, longitudinal (along the heading; the same at every point of the rigid
              body), >= 0
    accel     (R,) m/s^2, the longitudinal acceleration realised over the last step
    steer     (R,) rad, front-wheel steering angle
    yaw_rate  (R,) rad/s, realised over the last step
    """

    xy: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    steer: np.ndarray
    yaw_rate: np.ndarray

    def __post_init__(self) -> None:
        self.xy = np.asarray(self.xy, dtype=np.float64)
        if self.xy.ndim != 2 or self.xy.shape[1] != 2:
            raise ValueError(f"VehicleState.xy must be (R, 2), got {self.xy.shape}")
        for name in ("yaw", "speed", "accel", "steer", "yaw_rate"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (self.num_routes,):
                raise ValueError(f"VehicleState.{name} must be ({self.num_routes},), got {value.shape}")
            setattr(self, name, value)
        if np.any(self.speed < 0):
            raise ValueError("VehicleState.speed must be >= 0 (the ego does not reverse)")

    @property
    def num_routes(self) -> int:
        return int(self.xy.shape[0])

    def copy(self) -> VehicleState:
        return VehicleState(*(getattr(self, f.name).copy() for f in fields(self)))

    @classmethod
    def from_poses(
        cls, xy: np.ndarray, yaw: np.ndarray, speed: np.ndarray, steer: np.ndarray | None = None
    ) -> VehicleState:
        """A state from poses and speeds: acceleration and yaw rate 0, steering angle ``steer``
        (R,) rad or 0. (Starting on a curve, pass the curve's ``arctan(wheelbase * curvature)``:
        from a straight wheel the tracker first drifts outward, about 1 m on a 20 m circle at 8 m/s.)
        """
        yaw = np.asarray(yaw, dtype=np.float64)
        zeros = np.zeros(yaw.shape)
        steer = zeros if steer is None else np.asarray(steer, dtype=np.float64)
        xy, speed = np.asarray(xy, dtype=np.float64), np.asarray(speed, dtype=np.float64)
        return cls(xy, yaw, speed, zeros, steer, zeros)


def propagate(
    state: VehicleState,
    accel_cmd: np.ndarray,
    steer_rate_cmd: np.ndarray,
    dt: float,
    params: BicycleParams,
) -> VehicleState:
    """One forward-Euler step of the kinematic bicycle model (rear-axle reference).

    accel_cmd (R,) m/s^2 and steer_rate_cmd (R,) rad/s are clipped to ``params``' limits, then
    lagged (nuPlan's ``_update_commands``: ``a = a_prev + dt / (dt + tau_a) * (a_cmd - a_prev)``;
    the steering rate is scaled by ``dt / (dt + tau_s)``). Position and heading advance with the
    current speed and steering angle (``x' = v cos yaw``, ``y' = v sin yaw``,
    ``yaw' = v tan(steer) / wheelbase`` at the rear axle), then the speed (clipped to
    ``[0, max_speed]``) and the steering angle (clipped to ``+-max_steer``).
    """
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    n = state.num_routes
    accel_cmd = np.broadcast_to(np.asarray(accel_cmd, dtype=np.float64), (n,))
    steer_rate_cmd = np.broadcast_to(np.asarray(steer_rate_cmd, dtype=np.float64), (n,))
    p = params
    accel_cmd = np.clip(accel_cmd, -p.max_decel, p.max_accel)
    steer_rate = np.clip(steer_rate_cmd, -p.max_steer_rate, p.max_steer_rate)
    accel = state.accel + dt / (dt + p.accel_time_constant) * (accel_cmd - state.accel)
    steer_rate = dt / (dt + p.steer_time_constant) * steer_rate

    rear = rear_axle_xy(state.xy, state.yaw, p.rear_axle_offset)
    heading = np.stack([np.cos(state.yaw), np.sin(state.yaw)], axis=-1)
    yaw_rate = state.speed * np.tan(state.steer) / p.wheelbase
    rear = rear + (state.speed * dt)[:, None] * heading
    yaw = wrap_angle(state.yaw + yaw_rate * dt)
    speed = np.clip(state.speed + accel * dt, 0.0, p.max_speed)
    steer = np.clip(state.steer + steer_rate * dt, -p.max_steer, p.max_steer)
    return VehicleState(
        xy=centre_xy(rear, yaw, p.rear_axle_offset),
        yaw=yaw,
        speed=speed,
        accel=(speed - state.speed) / dt,
        steer=steer,
        yaw_rate=yaw_rate,
    )
