"""A planner's plan -> the reference trajectory the tracker follows.

Every planner outputs ``plan`` (R, K, 2): K absolute waypoints ``plan_dt`` apart (6 x 0.5 s), ego
frame of the current pose (x forward, y left, m, box centre). :func:`reference_from_plan` prepends
the origin (the ego at time 0), interpolates to the simulation step ``dt`` and moves the result to
the global frame.

Interpolation. NAVSIM resamples (x, y, heading) poses linearly; our plans carry no heading, and a
linear path cuts every curve's chords (0.1 m inside a 20 m circle at 8 m/s) with a tangent that
jumps at every waypoint (0.2 rad there); a C2 spline of x(t), y(t) overshoots a plan that stops
(it passes the stop point and comes back, a reversal whose tangent turns the car round); a
per-coordinate monotone cubic (PCHIP) flattens the curvature between waypoints. So the path and its
timing are interpolated apart:

- timing: the arc length s(t), a monotone cubic (PCHIP) through the waypoints' cumulative chord
  lengths at their times: the reference passes every waypoint at its time and never runs backwards;
- path: a cubic Hermite per segment in s, with unit tangents at the waypoints the mean of the two
  chords' directions and at the origin (and the last waypoint) the mirror image of the next (the
  previous) tangent about the chord between them, all exact on a circle through evenly spaced
  points;
- heading: a kinematic bicycle's for its box centre on this path: the tangent turned back by the
  slip angle ``asin(rear_axle_offset * curvature)`` (3.7 deg on a 20 m circle; the rear axle moves
  along the heading, the box centre does not), which the tracker, working at the rear axle, would
  otherwise fight as a standing heading error. A segment shorter than ``hold_distance`` (0.5 m per
  0.5 s), or one that points back (:func:`forward_segments`), keeps the previous heading (the
  current yaw at the start), so that a plan standing still, jittering in place or asking to back
  up does not spin the car;
- speed: the longitudinal speed (the box centre's velocity along the heading, from ds/dt).

Index 0 is the current position exactly; its heading is the plan's initial heading, which is the
current yaw for a plan that leaves along the current heading (one that does not shows the tracker
a heading error at once, which is how the tracker learns of it: measured in closed loop, forcing
the current yaw there instead doubles the error left from a 0.5 m offset after 5 s). Past the plan's
end the reference holds its last pose at speed 0 (:meth:`Reference.at`): the planner said nothing
about what comes after; the simulator re-plans every 0.5 s of a 3 s plan and the LQR looks 1 s
ahead, so a drive never gets there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from ntt.frames import wrap_angle
from ntt.geometry import unit_vectors
from ntt.sim.vehicle import BicycleParams, VehicleState


@dataclass
class Reference:
    """What the tracker follows, R routes, M poses ``dt`` apart; index 0 = the plan's start.

    xy (R, M, 2) m, global frame, box centre; yaw (R, M) rad; speed (R, M) m/s; dt s.
    Treated as immutable once built (the LQR tracker caches its profiles per Reference).
    """

    xy: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        self.xy = np.asarray(self.xy, dtype=np.float64)
        self.yaw = np.asarray(self.yaw, dtype=np.float64)
        self.speed = np.asarray(self.speed, dtype=np.float64)
        if self.xy.ndim != 3 or self.xy.shape[2] != 2 or self.xy.shape[1] < 2:
            raise ValueError(f"Reference.xy must be (R, M >= 2, 2), got {self.xy.shape}")
        if self.yaw.shape != self.xy.shape[:2] or self.speed.shape != self.xy.shape[:2]:
            got = f"{self.yaw.shape} / {self.speed.shape}"
            raise ValueError(f"Reference.yaw / speed must be {self.xy.shape[:2]}, got {got}")
        if not self.dt > 0:
            raise ValueError(f"Reference.dt must be > 0, got {self.dt}")

    @property
    def num_poses(self) -> int:
        return int(self.xy.shape[1])

    @property
    def duration(self) -> float:
        """s, time of the last pose."""
        return (self.num_poses - 1) * self.dt

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pose at time ``t`` s (linear between poses): xy (R, 2), yaw (R,), speed (R,).

        Before 0 the first pose; past :attr:`duration` the last pose at speed 0.
        """
        i = min(max(t / self.dt, 0.0), self.num_poses - 1.0)
        i = float(round(i)) if abs(i - round(i)) < 1e-9 else i  # a sample's time gives the sample
        i0 = min(int(np.floor(i)), self.num_poses - 2)
        w = i - i0
        xy = (1 - w) * self.xy[:, i0] + w * self.xy[:, i0 + 1]
        yaw = wrap_angle(self.yaw[:, i0] + w * wrap_angle(self.yaw[:, i0 + 1] - self.yaw[:, i0]))
        speed = (1 - w) * self.speed[:, i0] + w * self.speed[:, i0 + 1]
        if t > self.duration:
            speed = np.zeros_like(speed)
        return xy, yaw, speed


def forward_segments(chords: np.ndarray, long: np.ndarray) -> np.ndarray:
    """(R, K) bool: the plan's segments that move it on, those ``long`` (R, K) enough whose chord
    (R, K, 2) turns by less than 90 deg from the heading before it (the current one, x, for the
    first; then the last such segment's). A segment that points back is a plan to stop there (the
    ego does not reverse): a stopping planner's waypoints that fall just behind it, or a logged
    future that the ego has overshot, must not turn the car round."""
    heading = np.broadcast_to(np.array([1.0, 0.0]), chords[:, 0].shape).copy()  # (R, 2)
    out = np.zeros(long.shape, dtype=bool)
    for j in range(chords.shape[1]):
        out[:, j] = long[:, j] & ((chords[:, j] * heading).sum(-1) > 0)
        heading = np.where(out[:, j, None], unit_vectors(chords[:, j]), heading)
    return out


def _knot_tangents(chords: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """Unit path tangents (R, K + 1, 2) at the origin and the K waypoints, ego frame, from the
    chords (R, K, 2) between them; only chords of ``moving`` (R, K) segments count (an end beside
    a standing segment takes its neighbour's tangent)."""
    direction = np.where(moving[..., None], unit_vectors(chords), 0.0)  # (R, K, 2)
    inner = unit_vectors(direction[:, :-1] + direction[:, 1:])  # (R, K - 1, 2)

    def mirror(tangent: np.ndarray, chord: np.ndarray) -> np.ndarray:
        return 2 * (tangent * chord).sum(-1, keepdims=True) * chord - tangent

    if inner.shape[1] == 0:  # one waypoint: the chord itself
        return np.concatenate([direction, direction], axis=1)
    first = np.where(moving[:, :1], mirror(inner[:, 0], direction[:, 0]), inner[:, 0])
    last = np.where(moving[:, -1:], mirror(inner[:, -1], direction[:, -1]), inner[:, -1])
    return np.concatenate([first[:, None], inner, last[:, None]], axis=1)


def reference_from_plan(
    state: VehicleState,
    plan: np.ndarray,
    plan_dt: float = 0.5,
    dt: float = 0.1,
    hold_distance: float = 0.5,
    params: BicycleParams | None = None,
) -> Reference:
    """The reference through ``plan`` (R, K, 2), ego frame of ``state``'s pose, waypoints at
    ``plan_dt``, 2 ``plan_dt``, ... s; sampled every ``dt`` s from 0 to ``K plan_dt`` (M = K
    plan_dt / dt + 1 poses, the waypoints among them). ``hold_distance`` m and ``params`` (its
    rear-axle offset and steering limit: the slip angle): see the module docstring."""
    params = BicycleParams() if params is None else params
    plan = np.asarray(plan, dtype=np.float64)
    n = state.num_routes
    if plan.ndim != 3 or plan.shape[0] != n or plan.shape[1] < 1 or plan.shape[2] != 2:
        raise ValueError(f"plan must be (R={n}, K >= 1, 2), got {plan.shape}")
    if not np.all(np.isfinite(plan)):
        raise ValueError("plan holds non-finite waypoints")
    if not (dt > 0 and plan_dt > 0):
        raise ValueError(f"dt and plan_dt must be > 0, got {dt}, {plan_dt}")
    step = round(plan_dt / dt)
    if abs(plan_dt / dt - step) > 1e-9:
        raise ValueError(f"plan_dt ({plan_dt}) must be a multiple of dt ({dt})")
    if hold_distance < 0:
        raise ValueError(f"hold_distance must be >= 0, got {hold_distance}")
    k = plan.shape[1]
    knots = np.concatenate([np.zeros((n, 1, 2)), plan], axis=1)  # (R, K + 1, 2)
    chords = np.diff(knots, axis=1)
    length = np.linalg.norm(chords, axis=-1)  # (R, K)
    moving = forward_segments(chords, length >= max(hold_distance, 1e-9))
    tangent = _knot_tangents(chords, moving)

    # Timing: the arc length s(t) through the waypoints'.
    t = np.arange(k * step + 1) * dt
    cumulative = np.pad(np.cumsum(length, axis=1), ((0, 0), (1, 0)))  # (R, K + 1)
    arc = PchipInterpolator(np.arange(k + 1) * plan_dt, cumulative, axis=1)
    seg = np.minimum(np.arange(t.size) // step, k - 1)  # the segment of each sample (M,)
    seg_len = length[:, seg, None]  # (R, M, 1)
    u = np.divide(
        arc(t)[..., None] - cumulative[:, seg, None],
        seg_len,
        out=np.zeros_like(seg_len),
        where=seg_len > 1e-12,
    )
    u = np.clip(u, 0.0, 1.0)

    # Path: the cubic Hermite of each segment in u = (s - s_j) / |chord_j|, and its u-derivatives.
    p0, p1, m0, m1 = (
        knots[:, seg],
        knots[:, seg + 1],
        tangent[:, seg] * seg_len,
        tangent[:, seg + 1] * seg_len,
    )
    local = (2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * m0 + (3 * u**2 - 2 * u**3) * p1
    local = local + (u**3 - u**2) * m1
    local[:, ::step] = knots  # exactly the current position and the waypoints
    d1 = (6 * u**2 - 6 * u) * (p0 - p1) + (3 * u**2 - 4 * u + 1) * m0 + (3 * u**2 - 2 * u) * m1
    d2 = (12 * u - 6) * (p0 - p1) + (6 * u - 4) * m0 + (6 * u - 2) * m1
    norm = np.linalg.norm(d1, axis=-1)  # (R, M)
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    curvature = np.divide(cross, norm**3, out=np.zeros_like(norm), where=norm > 1e-9)

    # Heading: tangent minus slip (at most the slip at full steering), held on short segments.
    max_slip = np.arctan(params.rear_axle_offset * np.tan(params.max_steer) / params.wheelbase)
    sin_slip = np.clip(params.rear_axle_offset * curvature, -np.sin(max_slip), np.sin(max_slip))
    heading = np.arctan2(d1[..., 1], d1[..., 0]) - np.arcsin(sin_slip)
    known = moving[:, seg] & (norm > 1e-9)
    last = np.maximum.accumulate(np.where(known, np.arange(t.size), -1), axis=1)
    yaw_local = np.where(last >= 0, np.take_along_axis(heading, np.maximum(last, 0), axis=1), 0.0)

    # Longitudinal speed: the box centre's velocity (d1 / |chord| ds/dt) along the heading.
    velocity = (
        np.divide(d1, seg_len, out=np.zeros_like(d1), where=seg_len > 1e-12) * arc.derivative()(t)[..., None]
    )
    speed = np.maximum(velocity[..., 0] * np.cos(yaw_local) + velocity[..., 1] * np.sin(yaw_local), 0.0)

    c, s = np.cos(state.yaw)[:, None], np.sin(state.yaw)[:, None]
    xy = np.stack([c * local[..., 0] - s * local[..., 1], s * local[..., 0] + c * local[..., 1]], -1)
    yaw = wrap_angle(yaw_local + state.yaw[:, None])
    return Reference(xy=xy + state.xy[:, None], yaw=yaw, speed=speed, dt=dt)
