"""Settings of PDM-Closed (:mod:`ntt.sim.pdm_closed`), with the published defaults of
tuplan_garage's ``pdm_closed_planner.yaml`` (meters, seconds, m/s, m/s^2)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT, SIM_DT
from ntt.scenario.procedural.style import TrafficConfig
from ntt.sim.metrics.config import ClosedLoopMetricConfig


@dataclass(frozen=True)
class PDMClosedConfig:
    """PDM-Closed's proposals and scorer.

    Proposals (3 paths x 5 IDM target speeds = 15)
        lateral_offsets        m, the paths: the centerline shifted along its left normal
                               (tuplan_garage: the centerline and [-1, 1])
        speed_limit_fractions  the IDM target speeds as fractions of ``speed_limit``
                               (tuplan_garage: 0.2, 0.4, 0.6, 0.8, 1.0)
        speed_limit            m/s, the speed limit of every lane: the towns' limits are not in
                               MapData, so 50 km/h (tuplan_garage reads the lane's limit, else
                               its fallback 15 m/s)
        curve_lat_accel        m/s^2, the limit is lowered in curves to keep the lateral acceleration
        curve_decel            within this, braking ahead of them at this (the procedural world's
                               TrafficConfig.lat_accel / curve_decel; nuPlan's maps lower the limit
                               on turning connectors instead)
        horizon_s, dt          the proposals' horizon and step (tuplan_garage: 40 poses at 0.1 s)
        centerline_spacing     m between the points of the paths
        lane_change_length     m, a lane change of the route blends the two lanes over this
                               (the procedural expert's TrafficConfig.lane_change_length, 40 m;
                               tuplan_garage's paths change no lanes)
        lookahead_s            the driving corridor (where leaders are sought) reaches the highest
                               target speed x this ahead (tuplan_garage: its 8 s trajectory)
        projection_behind_m    the ego's projection onto the route's centerline is searched this
        projection_ahead_m     far behind and ahead of the previous re-plan's
        relevance_margin_m     the scorer skips a box that never comes within this of where the
                               proposals can drive (from behind the ego to their longest reach
                               with the TTC projection, across the paths, plus an ego length)
    IDM (tuplan_garage's BatchIDMPolicy parameters)
        min_gap 1 m, headway 1.5 s, accel_max 1.5 m/s^2, decel_max 3 m/s^2 (the braking limit too),
        accel_exponent 10 (tuplan_garage's free-road exponent; Treiber's IDM uses 4)
    Scorer
        area_stride            the map areas (lanes, drivable area, junctions, driving direction)
                               of every area_stride-th pose hold until the next (tuplan_garage's
                               forecast runs at 0.2 s)
        ttc_offsets_s          the ego box is projected at constant velocity this far ahead of each
                               proposal pose for the TTC (tuplan_garage: 0, 0.3, 0.6, 0.9 s)
        tie_tolerance          proposals scoring within this of the best are tied (the tie goes to
                               the higher target speed, then the smaller offset)
        progress_threshold_m   below this best progress every proposal's relative progress is 1
                               (tuplan_garage 0.1 m; NAVSIM uses 5 m)
        metrics                the nuPlan thresholds the scorer shares with the drive's metrics
                               (collision classes, drivable tolerance, driving direction, making
                               progress, TTC angles and speed, comfort bounds, the weights)
    """

    lateral_offsets: tuple[float, ...] = (-1.0, 0.0, 1.0)
    speed_limit_fractions: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    speed_limit: float = 13.9
    curve_lat_accel: float = TrafficConfig.lat_accel
    curve_decel: float = TrafficConfig.curve_decel
    horizon_s: float = 4.0
    dt: float = SIM_DT
    centerline_spacing: float = 0.5
    lane_change_length: float = TrafficConfig.lane_change_length
    lookahead_s: float = 8.0
    projection_behind_m: float = 10.0
    projection_ahead_m: float = 50.0
    relevance_margin_m: float = 4.0
    min_gap: float = 1.0
    headway: float = 1.5
    accel_max: float = 1.5
    decel_max: float = 3.0
    accel_exponent: float = 10.0
    area_stride: int = 2
    ttc_offsets_s: tuple[float, ...] = (0.0, 0.3, 0.6, 0.9)
    progress_threshold_m: float = 0.1
    tie_tolerance: float = 0.01
    metrics: ClosedLoopMetricConfig = field(default_factory=ClosedLoopMetricConfig)

    def __post_init__(self) -> None:
        if len(self.lateral_offsets) == 0 or not all(math.isfinite(o) for o in self.lateral_offsets):
            raise ValueError(
                f"PDMClosedConfig.lateral_offsets must be finite, at least one: {self.lateral_offsets}"
            )
        if len(self.speed_limit_fractions) == 0 or not all(f > 0 for f in self.speed_limit_fractions):
            got = self.speed_limit_fractions
            raise ValueError(f"PDMClosedConfig.speed_limit_fractions must be > 0, at least one: {got}")
        positive = (
            "speed_limit",
            "curve_lat_accel",
            "curve_decel",
            "dt",
            "centerline_spacing",
            "lookahead_s",
            "min_gap",
            "accel_max",
        )
        positive += ("decel_max", "accel_exponent", "projection_ahead_m", "lane_change_length")
        non_negative = (
            "headway",
            "projection_behind_m",
            "progress_threshold_m",
            "relevance_margin_m",
            "tie_tolerance",
        )
        for name in positive + non_negative:
            value = getattr(self, name)
            bad = not math.isfinite(value) or value < 0 or (value == 0 and name in positive)
            if bad:
                raise ValueError(
                    f"PDMClosedConfig.{name} must be {'> 0' if name in positive else '>= 0'}: {value}"
                )
        plan_s = FUTURE_FRAMES * KEYFRAME_DT
        steps = self.horizon_s / self.dt
        if self.horizon_s < plan_s or abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"PDMClosedConfig.horizon_s must be a multiple of dt ({self.dt}) and >= the plan's "
                f"{plan_s} s: {self.horizon_s}"
            )
        if abs(KEYFRAME_DT / self.dt - round(KEYFRAME_DT / self.dt)) > 1e-6:
            raise ValueError(f"PDMClosedConfig.dt must divide the plan's {KEYFRAME_DT} s: {self.dt}")
        if not (isinstance(self.area_stride, int) and self.area_stride >= 1):
            raise ValueError(f"PDMClosedConfig.area_stride must be an integer >= 1: {self.area_stride}")
        if len(self.ttc_offsets_s) == 0 or min(self.ttc_offsets_s) < 0:
            raise ValueError(
                f"PDMClosedConfig.ttc_offsets_s must be >= 0, at least one: {self.ttc_offsets_s}"
            )

    @property
    def num_steps(self) -> int:
        """Poses per proposal, the current one included."""
        return round(self.horizon_s / self.dt) + 1

    @property
    def top_speed(self) -> float:
        """m/s, the highest IDM target speed."""
        return max(self.speed_limit_fractions) * self.speed_limit

    @property
    def ttc_steps(self) -> tuple[int, ...]:
        """The TTC projections in steps of ``dt``."""
        return tuple(round(t / self.dt) for t in self.ttc_offsets_s)
