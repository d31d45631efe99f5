"""PDM-Closed's score of each proposal (tuplan_garage ``PDMScorer.score_proposals`` and
``_aggregate_scores``): the map areas of the simulated poses, the metric terms of
:mod:`ntt.sim.pdm_scorer`, the progress along the centerline, and their aggregate.

The aggregate adds nuPlan's making-progress multiplier to tuplan_garage's (its scorer has none):
a proposal whose progress relative to the best one is below ``min_progress_ratio`` scores 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from ntt.geometry import arc_length
from ntt.scenario.schema import MapData
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.scores import weighted_terms
from ntt.sim.pdm_areas import EgoAreas, ego_areas
from ntt.sim.pdm_config import PDMClosedConfig
from ntt.sim.pdm_forecast import Forecast
from ntt.sim.pdm_paths import frenet
from ntt.sim.pdm_scorer import (
    EgoPoses,
    comfortable,
    driving_direction,
    no_at_fault_collisions,
    time_to_collision_ok,
)


@dataclass
class ProposalScores:
    """Per proposal (R, P): the multipliers no_collision, drivable_area, driving_direction,
    making_progress; the weighted terms progress (relative to the best proposal's), ttc, comfort;
    progress_m (m along the centerline, >= 0) and the total score."""

    no_collision: np.ndarray
    drivable_area: np.ndarray
    driving_direction: np.ndarray
    making_progress: np.ndarray
    progress: np.ndarray
    ttc: np.ndarray
    comfort: np.ndarray
    progress_m: np.ndarray
    total: np.ndarray


def aggregate(
    nc: np.ndarray,
    dac: np.ndarray,
    ddc: np.ndarray,
    progress_m: np.ndarray,
    ttc: np.ndarray,
    comfort: np.ndarray,
    threshold_m: float,
    cfg: ClosedLoopMetricConfig,
) -> ProposalScores:
    """tuplan_garage's ``_aggregate_scores`` with nuPlan's making-progress multiplier (all (R, P)):
    the progress masked by the multipliers over its best (1 for all where the best is at most
    ``threshold_m``), MP = relative progress >= ``min_progress_ratio``, total = NC DAC DDC MP x
    (w_EP EP + w_TTC TTC + w_C C) / (w_EP + w_TTC + w_C)."""
    multipliers = nc * dac * ddc
    masked = progress_m * multipliers
    best = masked.max(-1, keepdims=True)
    relative = np.where(best > threshold_m, masked / np.maximum(best, 1e-12), 1.0)
    mp = (relative >= cfg.min_progress_ratio).astype(np.float64)
    total = multipliers * mp * weighted_terms(relative, ttc, comfort, cfg)
    return ProposalScores(nc, dac, ddc, mp, relative, ttc, comfort, progress_m, total)


def held_areas(
    maps: Sequence[MapData],
    route_lanes: Sequence[np.ndarray],
    ego: EgoPoses,
    stride: int,
    cfg: ClosedLoopMetricConfig,
) -> tuple[EgoAreas, EgoAreas]:
    """The areas of every ``stride``-th pose (R, P, T / stride) and those held over the poses
    between (R, P, T)."""
    t = ego.xy.shape[2]
    sub = ego_areas(maps, route_lanes, ego.corners()[:, :, ::stride], ego.xy[:, :, ::stride], cfg)
    held = EgoAreas(*(np.repeat(getattr(sub, f.name), stride, -1)[..., :t] for f in fields(EgoAreas)))
    return sub, held


def centerline_progress(ego: EgoPoses, centers: np.ndarray) -> np.ndarray:
    """(R, P) m, the progress of each simulated proposal along its route's centerline window
    ``centers`` (R, M, 2), from its first pose to its last, at least 0."""
    progress = np.zeros(ego.yaw.shape[:2])
    for r, c in enumerate(centers):
        ends = frenet(ego.xy[r][:, [0, -1]].reshape(-1, 2), c, arc_length(c)).s.reshape(-1, 2)
        progress[r] = np.maximum(ends[:, 1] - ends[:, 0], 0.0)
    return progress


def score_proposals(
    maps: Sequence[MapData],
    route_lanes: Sequence[np.ndarray],
    centers: np.ndarray,
    ego: EgoPoses,
    fc: Forecast,
    cfg: PDMClosedConfig,
) -> ProposalScores:
    """The scores of R routes' simulated proposals ``ego`` against the forecast ``fc``, on each
    route's map with its same-direction lanes ``route_lanes`` and centerline window ``centers``
    (R, M, 2)."""
    metrics = cfg.metrics
    sub, areas = held_areas(maps, route_lanes, ego, cfg.area_stride, metrics)
    lateral = areas.spans_lanes | areas.off_drivable  # a lateral collision there is at fault
    return aggregate(
        no_at_fault_collisions(ego, fc, lateral, metrics),
        (~areas.off_drivable.any(-1)).astype(np.float64),
        driving_direction(ego.xy[:, :, :: cfg.area_stride], sub.oncoming, metrics),
        centerline_progress(ego, centers),
        time_to_collision_ok(ego, fc, lateral | areas.in_junction, cfg.ttc_steps, metrics),
        comfortable(ego.speed, ego.yaw, cfg.dt, metrics),
        cfg.progress_threshold_m,
        metrics,
    )
