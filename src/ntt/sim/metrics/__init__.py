"""Closed-loop metrics of one simulated drive: nuPlan's closed-loop score (CLS) and its
sub-scores, NAVSIM v1's PDM score, and raw rates (definitions: docs/metrics.md, "Closed loop")."""

from ntt.sim.metrics.collisions import Collisions, CollisionType
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.drive import Drive
from ntt.sim.metrics.scores import aggregate, score_drive

__all__ = ["ClosedLoopMetricConfig", "CollisionType", "Collisions", "Drive", "aggregate", "score_drive"]
