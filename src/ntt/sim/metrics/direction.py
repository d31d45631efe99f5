"""Driving-direction compliance: nuPlan's ``driving_direction_compliance.py`` (thresholds from
``driving_direction_compliance_statistics.yaml``: 1 s, 2 m, 6 m).

Each step's progress along the lane is the change of the arc length of the ego centre's
projection on the lane it is on (:func:`ntt.sim.metrics.lanes.assign_lanes`), counted while the
ego stays on the same lane (0 at a step that enters a lane or is on none). The distance driven
against the lanes is the most negative sum of that progress over any ``direction_window_s``
window (the displacement between two steps that far apart). nuPlan's code sums one step more
(``progress[i - n : i + 1]``, 1.1 s at 10 Hz); this window is exactly the stated second."""

from __future__ import annotations

import numpy as np

from ntt.sim.metrics.config import ClosedLoopMetricConfig


def lane_progress(lane: np.ndarray, arc: np.ndarray) -> np.ndarray:
    """(T,) progress (m) along the lane per step from :func:`assign_lanes`'s lane (T,) and arc (T,)."""
    same = np.zeros(len(lane), dtype=bool)
    same[1:] = (lane[1:] == lane[:-1]) & (lane[1:] >= 0)
    out = np.zeros(len(lane))
    out[1:] = np.where(same[1:], arc[1:] - arc[:-1], 0.0)
    return out


def max_wrong_way_m(progress: np.ndarray, dt: float, cfg: ClosedLoopMetricConfig) -> float:
    """The most distance (m, >= 0) driven against the lanes within any window of
    ``direction_window_s``."""
    n = max(1, int(round(cfg.direction_window_s / dt)))
    cum = np.concatenate([[0.0], np.cumsum(progress)])
    end = np.arange(1, len(cum))
    window = cum[end] - cum[np.maximum(0, end - n)]  # the windows ending at each step (shorter at the start)
    return float(max(0.0, -window.min()))


def driving_direction_compliance(wrong_way_m: float, cfg: ClosedLoopMetricConfig) -> float:
    """1.0 below ``direction_compliance_m``, 0.5 below ``direction_violation_m``, else 0.0."""
    if wrong_way_m < cfg.direction_compliance_m:
        return 1.0
    return 0.5 if wrong_way_m < cfg.direction_violation_m else 0.0
