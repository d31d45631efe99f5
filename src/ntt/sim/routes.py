"""The routes of a closed-loop run: procedural scenarios of a split's towns, generated long enough
for the route, each driven from its expert's logged state at :attr:`SimConfig.start_step`.

Route i is the scenario of seed ``seed_base[split] + i`` in the split's town style (the data
config's), generated with ``traffic.duration_s = SimConfig.scenario_s`` (the history, the route
and one plan horizon), so it is not the data set's 20 s scenario of the same seed: the town and
the expert's route are drawn from the same seed, the traffic around a longer drive. The route to
follow is the expert's (``Scenario.route``); its navigation path and its error come from the
sample builder, seeded by (data seed, route index) as the data set's samples are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ntt.data.splits import check_split, plain_config
from ntt.frames import wrap_angle
from ntt.scenario.schema import Scenario
from ntt.scenario.sources import ScenarioJob, make_scenario, town_style, traffic_config
from ntt.sim.config import SimConfig

TURN_DEG = 30.0  # a junction connector turning the heading by more than this is a turn (deg)
NEAR_M = 2.0  # a connector counts as driven when the expert passes this close to its midpoint (m)


@dataclass
class SimRoute:
    """One route: its job (seed, index) and the logged scenario the simulation starts from."""

    job: ScenarioJob
    log: Scenario
    turns: bool  # the expert turns at a junction within the route (derived from the expert's log)


def route_jobs(data_cfg: Mapping, sim: SimConfig) -> list[ScenarioJob]:
    """The ``sim.num_routes`` scenario jobs of ``sim.split`` (ValueError for a source that is not
    procedural: a logged real scene cannot be driven differently from its log)."""
    cfg = plain_config(data_cfg)
    check_split(sim.split)
    if cfg.get("source") != "procedural":
        raise ValueError(
            f"ntt-sim drives the procedural towns only (data.source={cfg.get('source')!r}): "
            "a logged scene holds no traffic that can react to another drive"
        )
    style = town_style(cfg, sim.split)
    traffic = dataclasses.replace(traffic_config(cfg), duration_s=sim.scenario_s)
    seed0 = int(cfg["seed_base"][sim.split])
    return [
        ScenarioJob("procedural", sim.split, i, seed0 + i, style=style, traffic=traffic)
        for i in range(sim.num_routes)
    ]


def expert_turns(log: Scenario, first: int, last: int) -> bool:
    """Whether the expert drives, between steps ``first`` and ``last``, through a junction
    connector of its route that turns by more than :data:`TURN_DEG`."""
    m, xy = log.map, log.ego.xy[first : last + 1]
    for lane in log.route.lanes:
        if not m.lane_is_connector[lane]:
            continue
        pts = m.lanes[lane]
        d0, d1 = pts[1] - pts[0], pts[-1] - pts[-2]
        turn = abs(float(wrap_angle(np.arctan2(d1[1], d1[0]) - np.arctan2(d0[1], d0[0]))))
        mid = pts[len(pts) // 2]
        if np.degrees(turn) > TURN_DEG and np.linalg.norm(xy - mid, axis=1).min() < NEAR_M:
            return True
    return False


def make_routes(data_cfg: Mapping, sim: SimConfig) -> list[SimRoute]:
    """Every route of the run, generated and validated (DataError naming the seed otherwise)."""
    routes = []
    last = sim.start_step + sim.route_steps
    for job in route_jobs(data_cfg, sim):
        log = make_scenario(job)
        routes.append(SimRoute(job, log, expert_turns(log, sim.start_step, last)))
    return routes
