"""Settings of a closed-loop run (``conf/sim/default.yaml`` sets every field; ``sim.<field>=`` on
the ``ntt-sim`` command line).

Times in seconds, distances in meters. A route starts after ``HISTORY_FRAMES - 1`` key frames of
logged history (1.5 s, the model's ego history) and is simulated for ``route_s``; its scenario is
generated ``FUTURE_FRAMES`` key frames (3 s) longer than that, so that the expert's log covers the
last plan's horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

from ntt.frames import FUTURE_FRAMES, HISTORY_FRAMES, KEYFRAME_DT, SIM_DT

TRAFFIC_MODES = ("log", "reactive")
TRACKER_NAMES = ("lqr", "perfect")


@dataclass(frozen=True)
class SimConfig:
    """One closed-loop run over ``num_routes`` routes of a split's towns.

    num_routes      routes, scenario i of the split's seeds (seed_base[split] + i)
    split           the data config's split whose towns are driven (test: the held-out style)
    route_s         simulated time per route (s)
    replan_s        the planner runs every replan_s (s, a multiple of 0.1 in [0.1, 1.0]); each
                    plan starts at the current simulated state
    traffic         "log": every agent replays the expert's log (nuPlan's CLS-NR);
                    "reactive": vehicles react to the ego (:mod:`ntt.sim.traffic`)
    tracker         "lqr" (scored runs) or "perfect" (teleports onto the plan: debugging only)
    cover_margin    the static raster of the observation covers this much more around the logged
                    drive than the BEV range needs (m): the simulated ego may leave the logged track
    """

    num_routes: int = 50
    split: str = "test"
    route_s: float = 20.0
    replan_s: float = 0.5
    traffic: str = "reactive"
    tracker: str = "lqr"
    cover_margin: float = 20.0

    def __post_init__(self) -> None:
        if self.num_routes < 1:
            raise ValueError(f"sim.num_routes must be >= 1, got {self.num_routes}")
        if self.route_s <= 0:
            raise ValueError(f"sim.route_s must be > 0 s, got {self.route_s}")
        steps = self.replan_s / SIM_DT
        if not (0.1 - 1e-9 <= self.replan_s <= 1.0 + 1e-9 and abs(steps - round(steps)) < 1e-6):
            raise ValueError(
                f"sim.replan_s must be a multiple of {SIM_DT} s in [0.1, 1.0], got {self.replan_s}"
            )
        if self.traffic not in TRAFFIC_MODES:
            raise ValueError(f"sim.traffic must be one of {TRAFFIC_MODES}, got {self.traffic!r}")
        if self.tracker not in TRACKER_NAMES:
            raise ValueError(f"sim.tracker must be one of {TRACKER_NAMES}, got {self.tracker!r}")
        if self.cover_margin < 0:
            raise ValueError(f"sim.cover_margin must be >= 0 m, got {self.cover_margin}")

    @property
    def start_step(self) -> int:
        """The route's first simulated step: the first with the model's full ego history."""
        return (HISTORY_FRAMES - 1) * round(KEYFRAME_DT / SIM_DT)

    @property
    def route_steps(self) -> int:
        """Simulated steps of 0.1 s per route."""
        return round(self.route_s / SIM_DT)

    @property
    def replan_steps(self) -> int:
        return round(self.replan_s / SIM_DT)

    @property
    def scenario_s(self) -> float:
        """Length of the generated scenario (s): history, route and one plan horizon."""
        return (self.start_step + self.route_steps) * SIM_DT + FUTURE_FRAMES * KEYFRAME_DT
