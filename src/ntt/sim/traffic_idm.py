"""The Intelligent Driver Model of the reactive vehicles (``sim.traffic=reactive``): its settings
and its interaction term.

The parameters are nuPlan's IDM agents' (nuplan-devkit,
``nuplan/planning/script/config/simulation/observation/idm_agents_observation.yaml`` and
``nuplan/planning/simulation/observation/idm/idm_policy.py``): minimum gap 1 m, headway 1.5 s,
maximum acceleration 1 m/s^2, comfortable deceleration 2 m/s^2. nuPlan's free-road target speed
(10 m/s, or the lane's speed limit) has no counterpart: a reactive vehicle's free-road target is
its logged progress (:mod:`ntt.sim.traffic`). Deliberate differences, each named where it acts:

- the braking limit is ``max_decel`` (6 m/s^2, the procedural world's braking limit of traffic),
  not nuPlan's ``decel_max``: nuPlan clips the IDM at its comfortable deceleration, so a vehicle
  behind an ego that brakes harder than 2 m/s^2 cannot avoid running into it, an artefact that
  the IDM's own interaction term (which asks for more than b when the gap closes) is built to avoid;
- the desired gap's dynamic term is clamped at 0 as in Treiber's IDM (nuPlan omits the clamp, so
  that a much faster leader gives a negative desired gap whose square brakes the follower);
- free road and interaction combine by their minimum (the IDM+ of Schakel, Knoop and van Arem,
  2010) rather than by nuPlan's sum, so that a vehicle whose leaders are far ahead follows its
  log exactly instead of drifting behind it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ntt.frames import SIM_DT


@dataclass(frozen=True)
class ReactiveConfig:
    """Reactive traffic (units: m, s, m/s, m/s^2).

    accel_max           IDM maximum acceleration a (nuPlan 1.0); a vehicle whose log accelerates
                        harder keeps its logged acceleration
    decel_max           IDM comfortable deceleration b (nuPlan 2.0); also the deceleration at
                        which a delayed vehicle closes in on its logged progress
    min_gap             IDM minimum bumper gap s0 (nuPlan 1.0)
    headway             IDM time headway T (nuPlan 1.5)
    max_decel           braking limit (nuPlan clips at decel_max; see the module docstring)
    static_speed        an agent whose logged speed never reaches this is static: it replays the
                        log and is nobody's leader (a static box keeps its place beside a logged
                        path, which the log shows to pass it); a vehicle that does is reactive
                        (nuPlan's IDM agents are every vehicle)
    lookahead_min       a vehicle looks for leaders this far ahead plus the IDM desired gap to a
                        standing leader at its speed (nuPlan keeps minimum_path_length = 20 m
                        plus target speed x headway of path ahead)
    corridor_margin     the corridor is the vehicle's width plus this on either side (nuPlan: 0)
    corridor_samples    rectangles along the corridor tested against the boxes
    on_log_tolerance    a vehicle within this of its logged progress is on its log; a pair of
                        agents both on their logs does not interact (the log is their joint
                        drive); the ego is always a possible leader
    clear_margin        a box that crosses the corridor and leaves it this long before the vehicle
                        could reach it (accelerating at its maximum) is no leader
    path_spacing        grid spacing of the logged paths
    dt                  simulation step
    """

    accel_max: float = 1.0
    decel_max: float = 2.0
    min_gap: float = 1.0
    headway: float = 1.5
    max_decel: float = 6.0
    static_speed: float = 0.5
    lookahead_min: float = 20.0
    corridor_margin: float = 0.2
    corridor_samples: int = 32
    on_log_tolerance: float = 1.0
    clear_margin: float = 0.5
    path_spacing: float = 0.5
    dt: float = SIM_DT

    def __post_init__(self) -> None:
        positive = (
            "accel_max",
            "decel_max",
            "min_gap",
            "max_decel",
            "corridor_samples",
            "path_spacing",
            "dt",
        )
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0 or (f.name in positive and value <= 0):
                bound = "> 0" if f.name in positive else ">= 0"
                raise ValueError(f"ReactiveConfig.{f.name} must be finite and {bound}, got {value}")
        if self.max_decel < self.decel_max:
            raise ValueError(
                f"ReactiveConfig.max_decel ({self.max_decel}) must be >= decel_max ({self.decel_max})"
            )


def desired_gap(v: np.ndarray, v_lead: np.ndarray, cfg: ReactiveConfig) -> np.ndarray:
    """IDM desired bumper gap s* (m) at speed ``v`` behind a leader at ``v_lead`` (m/s, along the
    path): ``s0 + max(0, v T + v (v - v_lead) / (2 sqrt(a b)))``."""
    dynamic = v * cfg.headway + v * (v - v_lead) / (2.0 * np.sqrt(cfg.accel_max * cfg.decel_max))
    return cfg.min_gap + np.maximum(dynamic, 0.0)


def interaction_accel(
    v: np.ndarray, v_lead: np.ndarray, gap: np.ndarray, accel: np.ndarray, cfg: ReactiveConfig
) -> np.ndarray:
    """IDM+ interaction term ``accel (1 - (s* / gap)^2)`` (m/s^2) for bumper gaps ``gap`` (m),
    the gap clamped at ``min_gap`` as nuPlan's ``idm_model`` does; ``accel`` is the vehicle's
    maximum acceleration."""
    ratio = desired_gap(v, v_lead, cfg) / np.maximum(gap, cfg.min_gap)
    return accel * (1.0 - ratio * ratio)
