"""Evaluation metrics (torchmetrics ``Metric`` objects with sum / cat states)."""

from ntt.metrics.collision_grid import VADGrid, grid_collisions
from ntt.metrics.heading import HeadingError
from ntt.metrics.offroad import OffRoad
from ntt.metrics.planning import PlanCollision, PlanL2
from ntt.metrics.subsets import SUBSETS, subset_masks
from ntt.metrics.target import TargetError

__all__ = [
    "SUBSETS",
    "HeadingError",
    "OffRoad",
    "PlanCollision",
    "PlanL2",
    "TargetError",
    "VADGrid",
    "grid_collisions",
    "subset_masks",
]
