"""Trackers: a :class:`~ntt.sim.reference.Reference` + the current state -> the next state.

:class:`LQRTracker` follows nuPlan's ``LQRTracker`` (nuplan-devkit
``nuplan/planning/simulation/controller/tracker/lqr.py`` and ``tracker_utils.py``; batched over
routes as NAVSIM's ``BatchLQRTracker``), its defaults those of nuPlan's ``lqr_tracker.yaml``:

- the reference's rear-axle poses give a velocity profile and a curvature profile by nuPlan's two
  regularised least-squares fits (jerk penalty, curvature-rate penalty);
- longitudinal (state: speed; input: acceleration): one LQR step over the whole horizon, the
  acceleration held for ``tracking_horizon`` steps to reach the reference speed at its end;
- lateral (states: lateral error, heading error, steering angle at the rear axle; input: steering
  rate): the Euler-discretised model ``e' = v psi``, ``psi' = v (steer / wheelbase - kappa)``,
  ``steer' = rate``, linearised about the speed profile of that acceleration and the reference
  curvature, lifted over the horizon and solved as one LQR step;
- near a standstill (reference and ego speeds both <= ``stopping_velocity``) a P controller on the
  speed and no steering.

The commands go through :func:`~ntt.sim.vehicle.propagate` (limits, lag, Euler). Differences from
nuPlan: the LQR's discretisation time is the reference's ``dt`` (nuPlan resamples the reference at
its own ``discretization_time``, 0.1 s as ours); the velocity fit uses that ``A^T A`` does not depend
on the headings (the same solution as nuPlan's, computed once for all routes).

Behaviour with these weights (measured in tests/test_sim_tracker.py): on a fixed 20 m circle at
8 m/s the box centre stays within 0.14 m (0.06 m after 5 s); re-planning every 0.5 s from the true
path, within 0.2 m; a 1 m offset closes within 4.5 s with a 0.28 m overshoot. The longitudinal loop
follows the speed 1 s ahead, not the position: braking to a stop it ends 1.9 m past a fixed
reference's stop point (re-planning from the current state recovers part of it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.frames import wrap_angle
from ntt.sim.reference import Reference
from ntt.sim.vehicle import BicycleParams, VehicleState, propagate, rear_axle_xy

INITIAL_CURVATURE_PENALTY = 1e-10  # nuPlan's: keeps the curvature fit regular at zero speed


@dataclass(frozen=True)
class LQRConfig:
    """nuPlan's ``lqr_tracker.yaml``: LQR weights, horizon, profile-fit penalties, stopping logic,
    except the lateral-error weight (10, nuPlan 1).

    q_longitudinal / r_longitudinal    speed-error / acceleration weights
    q_lateral                          (lateral error, heading error, steering angle) weights; with
                                       nuPlan's (1, 10, 0) the procedural expert, replayed through the
                                       tracker on 20 test routes, strays up to 1.58 m sideways from
                                       its log (median of the routes' maxima 0.64 m) and clips a
                                       parked car it passes 0.75 m clear of; (10, 10, 0): 0.62 m, 0.37 m
    r_lateral                          steering-rate weight
    tracking_horizon                   steps (of the reference's dt) the LQR looks ahead, > 1
    jerk_penalty                       velocity-fit regulariser on acceleration differences
    curvature_rate_penalty             curvature-fit regulariser on the curvature rate
    stopping_proportional_gain         1/s, P gain of the stopping controller
    stopping_velocity                  m/s, below it (ego and reference) the stopping controller acts
    """

    q_longitudinal: float = 10.0
    r_longitudinal: float = 1.0
    q_lateral: tuple[float, float, float] = (10.0, 10.0, 0.0)
    r_lateral: float = 1.0
    tracking_horizon: int = 10
    jerk_penalty: float = 1e-4
    curvature_rate_penalty: float = 1e-2
    stopping_proportional_gain: float = 0.5
    stopping_velocity: float = 0.2

    def __post_init__(self) -> None:
        if len(self.q_lateral) != 3 or min(self.q_lateral) < 0 or self.q_longitudinal < 0:
            q = f"{self.q_longitudinal}, {self.q_lateral}"
            raise ValueError(f"q weights must be >= 0 (q_lateral: 3 of them), got {q}")
        positive = ("r_longitudinal", "r_lateral", "jerk_penalty", "curvature_rate_penalty")
        positive += ("stopping_proportional_gain", "stopping_velocity")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"LQRConfig.{name} must be > 0: {getattr(self, name)}")
        if self.tracking_horizon < 2:
            raise ValueError(f"LQRConfig.tracking_horizon must be > 1: {self.tracking_horizon}")


def _cumulative(initial: np.ndarray, rates: np.ndarray, dt: float) -> np.ndarray:
    """(R,), (R, P) -> (R, P + 1): the profile from an initial value and its per-step rates."""
    return initial[:, None] + np.pad(np.cumsum(rates * dt, axis=1), ((0, 0), (1, 0)))


def reference_profiles(
    poses: np.ndarray, dt: float, jerk_penalty: float, curvature_rate_penalty: float
) -> tuple[np.ndarray, np.ndarray]:
    """nuPlan's ``get_velocity_curvature_profiles_with_derivatives_from_poses``, batched.

    poses (R, N >= 3, 3) rear-axle (x, y, yaw), ``dt`` s apart -> velocity (R, N - 1) m/s and
    curvature (R, N - 1) 1/m at the first N - 1 poses' times. Velocity: least squares of the
    displacements ``d_k = (v_0 + dt sum_{j<k} a_j) dt (cos yaw_k, sin yaw_k)`` plus
    ``jerk_penalty |diff(a)|^2``; curvature: of the heading changes
    ``dyaw_k = v_k dt (kappa_0 + dt sum_{1<=j<=k} kappa'_j)`` plus ``curvature_rate_penalty |kappa'|^2``.
    """
    m = poses.shape[1] - 1
    d = np.diff(poses, axis=1)
    along = np.cos(poses[:, :-1, 2]) * d[..., 0] + np.sin(poses[:, :-1, 2]) * d[..., 1]  # (R, M)
    coef = np.concatenate([np.full((m, 1), dt), dt * dt * np.tri(m, m - 1, k=-1)], axis=1)  # (M, M)
    jerk = np.diff(np.eye(m - 1), axis=0)  # (M - 2, M - 1)
    jerk = np.concatenate([np.zeros((m - 2, 1)), jerk], axis=1)
    x = np.linalg.solve(coef.T @ coef + jerk_penalty * jerk.T @ jerk, coef.T @ along.T).T  # (R, M)
    velocity = _cumulative(x[:, 0], x[:, 1:], dt)

    lower = np.concatenate([np.ones((m, 1)), dt * np.tri(m)[:, 1:]], axis=1)  # (M, M)
    a = (velocity * dt)[:, :, None] * lower  # (R, M, M)
    reg = np.diag(np.r_[INITIAL_CURVATURE_PENALTY, np.full(m - 1, curvature_rate_penalty)])
    rhs = np.einsum("rkj,rk->rj", a, wrap_angle(d[..., 2]))
    x = np.linalg.solve(np.einsum("rki,rkj->rij", a, a) + reg, rhs[..., None])[..., 0]
    return velocity, _cumulative(x[:, 0], x[:, 1:], dt)


def _interp(profile: np.ndarray, index: np.ndarray) -> np.ndarray:
    """profile (R, P) at fractional indices (H,) (clamped to [0, P - 1]) -> (R, H)."""
    i = np.clip(index, 0.0, profile.shape[1] - 1.0)
    i0 = np.minimum(np.floor(i).astype(int), max(profile.shape[1] - 2, 0))
    i1 = np.minimum(i0 + 1, profile.shape[1] - 1)
    return (1 - (i - i0)) * profile[:, i0] + (i - i0) * profile[:, i1]


class LQRTracker:
    """nuPlan's LQR tracker over R routes (see the module docstring); ``weights``: :class:`LQRConfig`."""

    def __init__(self, params: BicycleParams, **weights) -> None:
        self.params = params
        self.config = LQRConfig(**weights)
        self._cache: tuple[Reference, np.ndarray, np.ndarray] | None = None

    def _profiles(self, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        if self._cache is None or self._cache[0] is not ref:
            if ref.num_poses < 3:
                raise ValueError(f"the LQR tracker needs a reference of >= 3 poses, got {ref.num_poses}")
            rear = rear_axle_xy(ref.xy, ref.yaw, self.params.rear_axle_offset)
            poses = np.concatenate([rear, ref.yaw[..., None]], axis=-1)
            cfg = self.config
            profiles = reference_profiles(poses, ref.dt, cfg.jerk_penalty, cfg.curvature_rate_penalty)
            self._cache = (ref, *profiles)
        return self._cache[1], self._cache[2]

    def step(self, state: VehicleState, ref: Reference, elapsed: float, dt: float) -> VehicleState:
        """The state ``dt`` s later, tracking ``ref`` from ``elapsed`` s after its start."""
        if ref.xy.shape[0] != state.num_routes:
            raise ValueError(f"reference has {ref.xy.shape[0]} routes, the state {state.num_routes}")
        cfg, tau, h = self.config, ref.dt, self.config.tracking_horizon
        velocity, curvature = self._profiles(ref)
        index = elapsed / tau

        # Initial errors at the rear axle, in the reference pose's frame.
        xy_ref, yaw_ref, _ = ref.at(elapsed)
        offset = self.params.rear_axle_offset
        d = rear_axle_xy(state.xy, state.yaw, offset) - rear_axle_xy(xy_ref, yaw_ref, offset)
        lateral = -d[:, 0] * np.sin(yaw_ref) + d[:, 1] * np.cos(yaw_ref)
        x0 = np.stack([lateral, wrap_angle(state.yaw - yaw_ref), state.steer], axis=-1)

        v = state.speed
        v_ref = _interp(velocity, np.array([index + h]))[:, 0]
        b = h * tau  # the speed after h steps of a held acceleration: v + b a
        accel = -b * cfg.q_longitudinal * (v - v_ref) / (b * b * cfg.q_longitudinal + cfg.r_longitudinal)
        v_lin = v[:, None] + accel[:, None] * tau * np.arange(h)
        rate = self._lateral(x0, v_lin, _interp(curvature, index + np.arange(h)), tau)

        stop = (v_ref <= cfg.stopping_velocity) & (v <= cfg.stopping_velocity)
        accel = np.where(stop, -cfg.stopping_proportional_gain * (v - v_ref), accel)
        rate = np.where(stop, 0.0, rate)
        return propagate(state, accel, rate, dt, self.params)

    def _lateral(self, x0: np.ndarray, v: np.ndarray, kappa: np.ndarray, tau: float) -> np.ndarray:
        """Steering rate (R,) rad/s minimising ``|x_h|_Q^2 + r u^2`` for the lifted lateral model.

        x0 (R, 3) initial (lateral error m, heading error rad, steering angle rad); v, kappa (R, H)
        the linearisation speed (m/s) and curvature (1/m) at each step.
        """
        n, h = v.shape
        a = np.tile(np.eye(3), (n, 1, 1))
        b = np.zeros((n, 3))
        g = np.zeros((n, 3))
        for k in range(h):
            step = np.tile(np.eye(3), (n, 1, 1))
            step[:, 0, 1] = v[:, k] * tau
            step[:, 1, 2] = v[:, k] * tau / self.params.wheelbase
            a = step @ a
            b = np.einsum("rij,rj->ri", step, b)
            b[:, 2] += tau
            g = np.einsum("rij,rj->ri", step, g)
            g[:, 1] -= v[:, k] * kappa[:, k] * tau
        error = np.einsum("rij,rj->ri", a, x0) + g  # x_h with no input
        error[:, 1:] = wrap_angle(error[:, 1:])
        q = np.asarray(self.config.q_lateral)
        return -(b * q * error).sum(-1) / ((b * q * b).sum(-1) + self.config.r_lateral)


class PerfectTracker:
    """Debugging only: puts the ego exactly on the reference at ``elapsed + dt`` (no limits).

    ``accel`` and ``yaw_rate`` are the step's finite differences; ``steer`` the bicycle model's
    angle for that yaw rate at the new speed (0 when standing).
    """

    def __init__(self, params: BicycleParams, **unused) -> None:
        if unused:
            raise ValueError(f"PerfectTracker takes no options, got {sorted(unused)}")
        self.params = params

    def step(self, state: VehicleState, ref: Reference, elapsed: float, dt: float) -> VehicleState:
        if ref.xy.shape[0] != state.num_routes:
            raise ValueError(f"reference has {ref.xy.shape[0]} routes, the state {state.num_routes}")
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        xy, yaw, speed = ref.at(elapsed + dt)
        yaw_rate = wrap_angle(yaw - state.yaw) / dt
        curvature = np.divide(yaw_rate, speed, out=np.zeros_like(speed), where=speed > 0)
        return VehicleState(
            xy=xy,
            yaw=yaw,
            speed=speed,
            accel=(speed - state.speed) / dt,
            steer=np.arctan(self.params.wheelbase * curvature),
            yaw_rate=yaw_rate,
        )


TRACKERS: dict[str, type] = {"lqr": LQRTracker, "perfect": PerfectTracker}
