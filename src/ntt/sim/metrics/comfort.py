"""Comfort: nuPlan's ``ego_is_comfortable.py`` over its six low-level metrics (``ego_lon_acceleration``,
``ego_lat_acceleration``, ``ego_jerk``, ``ego_lon_jerk``, ``ego_yaw_rate``,
``ego_yaw_acceleration``; bounds from their ``*_statistics.yaml``), with the derivatives
estimated as nuPlan's ``state_extractors.py`` does:

- accelerations (longitudinal, lateral, magnitude): the state's acceleration smoothed by a
  Savitzky-Golay filter (window ``accel_window`` = 8, order 2);
- jerks: the first derivative of that smoothed acceleration by a Savitzky-Golay filter (window
  15, order 2): the magnitude's derivative for ``ego_jerk``, the longitudinal one's for
  ``ego_lon_jerk``;
- yaw rate and yaw acceleration: the first (order 2) and second (order 3) derivative of the
  unwrapped heading by a Savitzky-Golay filter of window 5 (nuPlan's ``approximate_derivatives``
  default: ``extract_ego_yaw_rate`` does not pass its window on).

Windows are cut to the drive's length. A metric passes when every value lies strictly inside
its bounds. nuPlan reads the acceleration from the simulated state; the Drive has none, so it
is estimated from the states: longitudinal = d(speed)/dt, lateral = speed x d(yaw)/dt (the
bicycle model's centripetal acceleration), both by central differences (``np.gradient``)."""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.drive import Drive

COMFORT_CHECKS = ("lon_accel", "lat_accel", "jerk", "lon_jerk", "yaw_rate", "yaw_accel")


def _savgol(y: np.ndarray, window: int, poly: int, deriv: int = 0, dt: float = 1.0) -> np.ndarray:
    """Savitzky-Golay filter of ``y`` (..., T) along its last axis, the window cut to T."""
    return savgol_filter(y, window_length=min(window, y.shape[-1]), polyorder=poly, deriv=deriv, delta=dt)


def signals_of(
    speed: np.ndarray, yaw: np.ndarray, dt: float, cfg: ClosedLoopMetricConfig
) -> dict[str, np.ndarray]:
    """The six signals of tracks with ``speed`` (..., T) m/s and ``yaw`` (..., T) rad, ``dt`` s
    apart, along the last axis (see the module docstring): lon_accel, lat_accel (m/s^2), jerk,
    lon_jerk (m/s^3), yaw_rate (rad/s), yaw_accel (rad/s^2), each (..., T)."""
    heading = np.unwrap(yaw, axis=-1)
    lon_raw = np.gradient(speed, dt, axis=-1)
    lat_raw = speed * np.gradient(heading, dt, axis=-1)
    lon = _savgol(lon_raw, cfg.accel_window, cfg.accel_poly)
    lat = _savgol(lat_raw, cfg.accel_window, cfg.accel_poly)
    mag = _savgol(np.hypot(lon_raw, lat_raw), cfg.accel_window, cfg.accel_poly)
    return {
        "lon_accel": lon,
        "lat_accel": lat,
        "jerk": _savgol(mag, cfg.jerk_window, cfg.jerk_poly, 1, dt),
        "lon_jerk": _savgol(lon, cfg.jerk_window, cfg.jerk_poly, 1, dt),
        "yaw_rate": _savgol(heading, cfg.yaw_window, cfg.yaw_rate_poly, 1, dt),
        "yaw_accel": _savgol(heading, cfg.yaw_window, cfg.yaw_accel_poly, 2, dt),
    }


def within_bounds(signals: dict[str, np.ndarray], cfg: ClosedLoopMetricConfig) -> dict[str, np.ndarray]:
    """Each of :data:`COMFORT_CHECKS` (...) bool: its signal (..., T) stays strictly inside its
    bounds at every step."""
    bounds = {
        "lon_accel": (cfg.min_lon_accel, cfg.max_lon_accel),
        "lat_accel": (-cfg.max_abs_lat_accel, cfg.max_abs_lat_accel),
        "jerk": (-cfg.max_abs_jerk, cfg.max_abs_jerk),
        "lon_jerk": (-cfg.max_abs_lon_jerk, cfg.max_abs_lon_jerk),
        "yaw_rate": (-cfg.max_abs_yaw_rate, cfg.max_abs_yaw_rate),
        "yaw_accel": (-cfg.max_abs_yaw_accel, cfg.max_abs_yaw_accel),
    }
    return {name: ((signals[name] > lo) & (signals[name] < hi)).all(-1) for name, (lo, hi) in bounds.items()}


def comfort_signals(drive: Drive, cfg: ClosedLoopMetricConfig) -> dict[str, np.ndarray]:
    """The six signals (T,) of a drive (:func:`signals_of`)."""
    need = max(cfg.accel_poly, cfg.jerk_poly, cfg.yaw_rate_poly, cfg.yaw_accel_poly) + 1
    if drive.num_steps < need:
        raise ValueError(f"the comfort metrics need a drive of at least {need} steps, got {drive.num_steps}")
    return signals_of(drive.ego_speed, drive.ego_yaw, drive.dt, cfg)


def comfort_checks(drive: Drive, cfg: ClosedLoopMetricConfig) -> dict[str, bool]:
    """Each of :data:`COMFORT_CHECKS`: True when the signal stays strictly inside its bounds."""
    return {name: bool(ok) for name, ok in within_bounds(comfort_signals(drive, cfg), cfg).items()}


def ego_is_comfortable(checks: dict[str, bool]) -> float:
    """1.0 when all six checks pass, else 0.0."""
    return float(all(checks.values()))
