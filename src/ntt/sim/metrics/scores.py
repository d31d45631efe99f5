"""The scores of one drive and their aggregate over routes.

- ``cls``: nuPlan's closed-loop score of a scenario (the weighted-average aggregator of
  ``closed_loop_*_weighted_average.yaml``): NC x DAC x DDC x MP x (5 EP + 5 TTC + 2 C) / 12.
  nuPlan's weighted mean also holds speed-limit compliance (weight 4, over 16); the procedural
  world has no speed limits yet, so that term is left out of both numerator and denominator.
- ``pdms``: NAVSIM v1's PDM-score formula (``pdm_scorer.py``) NC x DAC x (5 TTC + 5 EP + 2 C) / 12,
  applied to the whole closed-loop drive with the nuPlan-style sub-scores above (NAVSIM scores a
  4 s open-loop plan: its TTC projects 0 to 0.9 s against the logged future, its EP divides by the
  best PDM-Closed proposal's progress and its NC keeps the worst collision, 0.5 for any number of
  obstacles, where nuPlan's gives 0 for two).
"""

from __future__ import annotations

import numpy as np

from ntt.sim.metrics.collisions import box_overlaps, find_collisions, no_at_fault_collisions
from ntt.sim.metrics.comfort import comfort_checks, ego_is_comfortable
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.direction import driving_direction_compliance, lane_progress, max_wrong_way_m
from ntt.sim.metrics.drivable import corners_on_drivable, drivable_area_compliance, offroad_share
from ntt.sim.metrics.drive import Drive
from ntt.sim.metrics.lanes import ego_lanes
from ntt.sim.metrics.progress import ego_progress_ratio, making_progress, route_completion, route_progress
from ntt.sim.metrics.route_rates import distance_m, per_km, stuck_s
from ntt.sim.metrics.ttc import time_to_collision, ttc_within_bound
from ntt.sim.metrics.wrong_exit import wrong_exit


def weighted_terms(ep: float, ttc: float, comfort: float, cfg: ClosedLoopMetricConfig) -> float:
    """(w_EP EP + w_TTC TTC + w_C C) / (w_EP + w_TTC + w_C), by default (5 EP + 5 TTC + 2 C) / 12."""
    w = (cfg.weight_progress, cfg.weight_ttc, cfg.weight_comfort)
    return (w[0] * ep + w[1] * ttc + w[2] * comfort) / sum(w)


def closed_loop_score(s: dict[str, float], cfg: ClosedLoopMetricConfig) -> float:
    """nuPlan's CLS from the sub-scores of :func:`score_drive`."""
    multipliers = (
        s["no_at_fault_collisions"]
        * s["drivable_area_compliance"]
        * s["driving_direction_compliance"]
        * s["making_progress"]
    )
    terms = weighted_terms(
        s["ego_progress"], s["time_to_collision_within_bound"], s["ego_is_comfortable"], cfg
    )
    return multipliers * terms


def pdm_score(s: dict[str, float], cfg: ClosedLoopMetricConfig) -> float:
    """NAVSIM v1's PDMS formula from the sub-scores of :func:`score_drive`."""
    multipliers = s["no_at_fault_collisions"] * s["drivable_area_compliance"]
    terms = weighted_terms(
        s["ego_progress"], s["time_to_collision_within_bound"], s["ego_is_comfortable"], cfg
    )
    return multipliers * terms


DEFAULT_CONFIG = ClosedLoopMetricConfig()


def score_drive(drive: Drive, cfg: ClosedLoopMetricConfig = DEFAULT_CONFIG) -> dict[str, float]:
    """Every closed-loop metric of one drive, as named floats (definitions: docs/metrics.md,
    "Closed loop")."""
    where = ego_lanes(drive)
    collisions = find_collisions(drive, box_overlaps(drive), where.spans_lanes, cfg)
    all_on = corners_on_drivable(drive.ego_corners(), drive.map.drivable, cfg.drivable_tolerance_m)
    wrong_way = max_wrong_way_m(lane_progress(where.lane, where.arc), drive.dt, cfg)
    ego_m = route_progress(drive.ego_xy, drive.route.polyline, cfg)
    expert_m = route_progress(drive.expert_xy, drive.route.polyline, cfg)
    ep = ego_progress_ratio(ego_m, expert_m, cfg)
    ttc = time_to_collision(drive, collisions, where.spans_lanes, where.in_junction, cfg)
    driven = distance_m(drive.ego_xy)
    at_fault = int(collisions.at_fault.sum())

    out = {
        "no_at_fault_collisions": no_at_fault_collisions(collisions, cfg),
        "drivable_area_compliance": drivable_area_compliance(all_on),
        "driving_direction_compliance": driving_direction_compliance(wrong_way, cfg),
        "making_progress": making_progress(ep, cfg),
        "ego_progress": ep,
        "time_to_collision_within_bound": ttc_within_bound(ttc, cfg),
        "ego_is_comfortable": ego_is_comfortable(comfort_checks(drive, cfg)),
    }
    out["cls"] = closed_loop_score(out, cfg)
    out["pdms"] = pdm_score(out, cfg)
    out.update(
        collisions=float(at_fault),
        collisions_all=float(len(collisions.agent)),
        collisions_per_km=per_km(at_fault, driven),
        offroad_share=offroad_share(all_on),
        route_completion=route_completion(ego_m, expert_m, cfg),
        stuck_s=stuck_s(drive, cfg),
        distance_m=driven,
        wrong_exit=wrong_exit(where.lane, drive.ego_xy, where.lane_map, drive.route.lanes, cfg),
        ego_progress_m=ego_m,
        expert_progress_m=expert_m,
        wrong_way_m=wrong_way,
    )
    return {k: float(v) for k, v in out.items()}


def aggregate(rows: list[dict[str, float]]) -> dict[str, float]:
    """The mean over routes of every key of :func:`score_drive`'s rows, as ``<key>``, and their
    population standard deviation (ddof 0), as ``<key>_std``."""
    if not rows:
        raise ValueError("aggregate needs at least one row")
    keys = list(rows[0])
    for i, row in enumerate(rows):
        if set(row) != set(keys):
            raise ValueError(
                f"row {i} has keys {sorted(set(row) ^ set(keys))} that row 0 has not, or lacks them"
            )
    values = np.array([[row[k] for k in keys] for row in rows], dtype=np.float64)
    out: dict[str, float] = {}
    for k, column in zip(keys, values.T, strict=True):
        out[k] = float(column.mean())
        out[f"{k}_std"] = float(column.std())
    return out
