"""The raw rates of a drive beside the scores: distance, time stuck, collisions per km."""

from __future__ import annotations

import numpy as np

from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.drive import Drive


def distance_m(xy: np.ndarray) -> float:
    """Length (m) of the path ``xy`` (T, 2): the sum of its steps."""
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def stuck_s(drive: Drive, cfg: ClosedLoopMetricConfig) -> float:
    """Time (s) the ego spent below ``stuck_speed_mps`` while the expert moved at or above it;
    the expert's speed is the norm of its velocity by central differences of ``expert_xy``."""
    expert_speed = np.linalg.norm(np.gradient(drive.expert_xy, drive.dt, axis=0), axis=1)
    stuck = (drive.ego_speed < cfg.stuck_speed_mps) & (expert_speed >= cfg.stuck_speed_mps)
    return float(stuck.sum() * drive.dt)


def per_km(count: float, meters: float) -> float:
    """``count`` per km driven: 0 without events, inf for events over no distance."""
    if count == 0:
        return 0.0
    return count / (meters / 1000.0) if meters > 0 else float("inf")
