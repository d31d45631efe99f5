"""Every threshold of the closed-loop metrics, with the published defaults (meters, seconds,
radians). Sources: nuplan-devkit's ``nuplan/planning/script/config/common/simulation_metric/``
(``high_level/*.yaml``, ``low_level/*.yaml``), the metric classes of
``nuplan/planning/metrics/evaluation_metrics/common/`` and the helpers they call
(``collision_utils.py``, ``idm/utils.py``, ``state_extractors.py``), and navsim's v1
``pdm_scorer.py`` for the PDM score's weights."""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class ClosedLoopMetricConfig:
    """Thresholds of :func:`ntt.sim.metrics.score_drive` (see docs/metrics.md, "Closed loop").

    Collisions (nuPlan ``no_ego_at_fault_collisions``)
        stopped_speed_mps      an ego or agent at or below this speed is stopped (nuPlan 0.05 m/s)
        behind_angle_deg       an agent is behind the ego when the bearing of its centre from the
                               ego heading exceeds this (nuPlan ``is_agent_behind``: 150 deg)
        max_collisions_vru     at-fault collisions tolerated per class group before the score is 0:
        max_collisions_vehicle score = prod over groups of max(0, 1 - n / (max + 1)); nuPlan 0, 0, 1
        max_collisions_object  (one static-object collision gives 0.5)
    Drivable area (nuPlan ``drivable_area_compliance``)
        drivable_tolerance_m   a corner within this of the drivable area is on it (nuPlan 0.3 m)
    Driving direction (nuPlan ``driving_direction_compliance``)
        direction_window_s     window of the distance driven against the lane (nuPlan 1 s)
        direction_compliance_m below this the score is 1 (nuPlan 2 m) ...
        direction_violation_m  ... below this 0.5, else 0 (nuPlan 6 m)
    Progress (nuPlan ``ego_progress_along_expert_route``, ``ego_is_making_progress``)
        progress_floor_m       nuPlan's ``score_progress_threshold`` (2 m): both progresses are
                               floored at it in the ratio; ego progress below minus it gives 0
        min_progress_ratio     making progress: ratio >= this (nuPlan 0.2)
        route_max_lateral_m    a pose farther than this from the route polyline is off the route
                               (its progress is not counted; stands in for nuPlan's roadblocks)
        route_search_margin_m  the projection onto the route searches within the distance driven
                               since the last on-route pose, plus this, of that pose's arc length
    Time to collision (nuPlan ``time_to_collision_within_bound``)
        ttc_step_s, ttc_horizon_s   constant-velocity projection step and horizon (0.1 s, 3 s)
        ttc_min_s              fails when the TTC at any step is not above this (0.95 s)
        ttc_stopped_speed_mps  no TTC while the ego is at or below this speed (nuPlan 5e-3 m/s)
        ahead_angle_deg        an agent is ahead when its bearing is below this (nuPlan 30 deg)
    Comfort (nuPlan ``ego_is_comfortable`` and its six low-level metrics)
        min_lon_accel, max_lon_accel   m/s^2 (-4.05, 2.40); max_abs_lat_accel 4.89 m/s^2
        max_abs_jerk 8.37, max_abs_lon_jerk 4.13 m/s^3; max_abs_yaw_rate 0.95 rad/s;
        max_abs_yaw_accel 1.93 rad/s^2. Every value must lie strictly inside its bounds.
        accel_window, accel_poly        Savitzky-Golay smoothing of the accelerations (8, 2)
        jerk_window, jerk_poly          its first derivative for the jerks (15, 2)
        yaw_window, yaw_rate_poly, yaw_accel_poly   derivatives of the heading (5; 2 and 3)
    Scores
        weight_progress, weight_ttc, weight_comfort   the weighted terms of nuPlan's CLS and
                               NAVSIM v1's PDMS (both 5, 5, 2; nuPlan's speed-limit term, weight
                               4, has no counterpart in the procedural world)
    Route rates
        stuck_speed_mps        the ego is stuck below this speed while the expert moves at or
                               above it (0.1 m/s)
        wrong_exit_min_m       distance driven on a road off the route after a junction connector
                               that makes a wrong exit (10 m)
    """

    stopped_speed_mps: float = 0.05
    behind_angle_deg: float = 150.0
    max_collisions_vru: int = 0
    max_collisions_vehicle: int = 0
    max_collisions_object: int = 1
    drivable_tolerance_m: float = 0.3
    direction_window_s: float = 1.0
    direction_compliance_m: float = 2.0
    direction_violation_m: float = 6.0
    progress_floor_m: float = 2.0
    min_progress_ratio: float = 0.2
    route_max_lateral_m: float = 6.0
    route_search_margin_m: float = 5.0
    ttc_step_s: float = 0.1
    ttc_horizon_s: float = 3.0
    ttc_min_s: float = 0.95
    ttc_stopped_speed_mps: float = 5e-3
    ahead_angle_deg: float = 30.0
    min_lon_accel: float = -4.05
    max_lon_accel: float = 2.40
    max_abs_lat_accel: float = 4.89
    max_abs_jerk: float = 8.37
    max_abs_lon_jerk: float = 4.13
    max_abs_yaw_rate: float = 0.95
    max_abs_yaw_accel: float = 1.93
    accel_window: int = 8
    accel_poly: int = 2
    jerk_window: int = 15
    jerk_poly: int = 2
    yaw_window: int = 5
    yaw_rate_poly: int = 2
    yaw_accel_poly: int = 3
    weight_progress: float = 5.0
    weight_ttc: float = 5.0
    weight_comfort: float = 2.0
    stuck_speed_mps: float = 0.1
    wrong_exit_min_m: float = 10.0

    def __post_init__(self) -> None:
        non_negative = ("stopped_speed_mps", "drivable_tolerance_m", "progress_floor_m", "min_progress_ratio")
        non_negative += ("ttc_stopped_speed_mps", "route_search_margin_m", "stuck_speed_mps", "ttc_min_s")
        non_negative += ("max_collisions_vru", "max_collisions_vehicle", "max_collisions_object")
        non_negative += ("weight_progress", "weight_ttc", "weight_comfort")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in non_negative and value < 0:
                raise ValueError(f"ClosedLoopMetricConfig.{f.name} must be >= 0, got {value}")
            if f.name not in non_negative and f.name != "min_lon_accel" and value <= 0:
                raise ValueError(f"ClosedLoopMetricConfig.{f.name} must be > 0, got {value}")
        if not self.min_lon_accel < 0 < self.max_lon_accel:
            raise ValueError(
                f"need min_lon_accel < 0 < max_lon_accel, got {self.min_lon_accel}, {self.max_lon_accel}"
            )
        if not self.direction_compliance_m <= self.direction_violation_m:
            raise ValueError("need direction_compliance_m <= direction_violation_m")
        if not 0 < self.ahead_angle_deg < self.behind_angle_deg < 180:
            raise ValueError("need 0 < ahead_angle_deg < behind_angle_deg < 180")
        if self.ttc_step_s >= self.ttc_horizon_s:
            raise ValueError("need ttc_step_s < ttc_horizon_s")
        if self.weight_progress + self.weight_ttc + self.weight_comfort <= 0:
            raise ValueError("the score weights must not all be 0")
        for window, poly in ((self.accel_window, self.accel_poly), (self.jerk_window, self.jerk_poly)):
            if poly >= window:
                raise ValueError(f"a Savitzky-Golay order ({poly}) must be below its window ({window})")
        if max(self.yaw_rate_poly, self.yaw_accel_poly) >= self.yaw_window:
            raise ValueError("the yaw derivatives' orders must be below yaw_window")
        if self.yaw_accel_poly < 2:
            raise ValueError("yaw_accel_poly must be >= 2 (a second derivative)")
