"""PDM-Closed (Dauner et al., "Parting with Misconceptions about Learning-based Vehicle Motion
Planning", CoRL 2023; tuplan_garage ``pdm_closed_planner.py``, ``abstract_pdm_closed_planner.py``),
the rule-based reference planner, as a :class:`~ntt.sim.drivers.Driver` of this simulator.

At each re-plan, for every route (vectorized over the routes and the proposals):

1. the route's centerline ahead of the ego and its lateral offsets (:mod:`.pdm_paths`);
2. the constant-velocity forecast of the agents near the ego (:mod:`.pdm_forecast`);
3. one proposal per path x IDM target speed: the IDM along the path behind the nearest box in its
   corridor, as poses every ``dt`` over ``horizon_s`` (:mod:`.pdm_proposals`);
4. each proposal tracked from the current state by the simulator's LQR tracker and bicycle
   (:mod:`.pdm_simulation`);
5. each simulated proposal scored against the forecast (:mod:`.pdm_scores`);
6. the best proposal's poses 0.5 .. 3 s ahead are the plan, in the ego frame of the current pose
   (tuplan_garage, too, outputs the proposal, not its simulation). Scores within ``tie_tolerance``
   tie; a tie goes to the higher target speed, then to the smaller offset (tuplan_garage takes the
   first proposal, the centerline's slowest, on exact ties only: an ego that left the centerline
   to pass an obstacle would then keep its offset for a progress gain of millimetres). Where every
   proposal scores 0 the centerline's slowest, which brakes hardest, is driven.

The plan reads only the route, the map and the simulated tracks up to ``step``, never the logged
ego's future. Differences from tuplan_garage besides those of each module: no emergency brake (its
stop trajectory when a collision is expected within 2 s below 5 m/s), no traffic lights (the towns
have none), and the centerline is cut afresh at every re-plan (tuplan_garage keeps the first one).
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from torch import Tensor

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT, to_ego
from ntt.geometry import arc_length
from ntt.sim.drivers import Plans
from ntt.sim.observation import RouteObserver
from ntt.sim.pdm_areas import route_direction_lanes
from ntt.sim.pdm_config import PDMClosedConfig
from ntt.sim.pdm_forecast import forecast_agents, select_agents
from ntt.sim.pdm_paths import RouteCenterline, along_paths, frenet, offset_paths
from ntt.sim.pdm_proposals import box_frenet, corridor_boxes, relevant_boxes, speed_limits, unroll_idm
from ntt.sim.pdm_scorer import EgoPoses
from ntt.sim.pdm_scores import ProposalScores, score_proposals
from ntt.sim.pdm_simulation import odometry_state, simulate_proposals
from ntt.sim.vehicle import BicycleParams

__all__ = ["DEFAULT_CONFIG", "PDMClosedConfig", "PDMClosedDriver", "PDMResult"]

DEFAULT_CONFIG = PDMClosedConfig()


@dataclass
class PDMResult:
    """One re-plan of R routes with P = K offsets x F speeds proposals (index k F + f), T poses.

    paths (R, K, M, 2) m, global; proposals (R, P, T, 2) m, global, the IDM poses; speed (R, P, T)
    m/s, theirs; simulated: the tracked proposals; scores; best (R,) the driven proposal; plan
    (R, 6, 2) its poses 0.5 .. 3 s ahead, ego frame of the current pose."""

    paths: np.ndarray
    proposals: np.ndarray
    speed: np.ndarray
    simulated: EgoPoses
    scores: ProposalScores
    best: np.ndarray
    plan: np.ndarray


class PDMClosedDriver:
    """PDM-Closed over the routes of a simulation (see the module docstring)."""

    name = "pdm_closed"

    def __init__(self, cfg: PDMClosedConfig = DEFAULT_CONFIG, params: BicycleParams | None = None):
        self.cfg, self.params = cfg, params or BicycleParams()
        self._routes: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # observer -> route data

    def plan(self, batch: dict[str, Tensor], step: int, observers: Sequence[RouteObserver]) -> Plans:
        return Plans(self.propose(step, observers).plan.astype(np.float32))

    def _route(self, obs: RouteObserver, step: int) -> tuple[RouteCenterline, np.ndarray]:
        """The route's centerline (built at its first re-plan, anew when time runs backwards) and
        its same-direction lanes."""
        cached = self._routes.get(obs)
        if cached is None or cached[2] > step:
            scn, cfg = obs.scenario, self.cfg
            extension = cfg.top_speed * cfg.lookahead_s + 4 * cfg.projection_ahead_m
            start = obs.ego.xy[step]
            line = RouteCenterline.from_route(scn.map, scn.route, start, cfg.lane_change_length, extension)
            cached = [line, route_direction_lanes(scn.map, scn.route), step]
            self._routes[obs] = cached
        cached[2] = step
        return cached[0], cached[1]

    def _centerlines(
        self, observers: Sequence[RouteObserver], step: int, xy: np.ndarray, num: int
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """(R, num, 2) each route's centerline from the ego's projection (``xy`` (R, 2)) on, and
        each route's same-direction lanes."""
        cfg, centers, lanes = self.cfg, [], []
        for r, obs in enumerate(observers):
            line, route_lanes = self._route(obs, step)
            start = line.project(xy[r], cfg.projection_behind_m, cfg.projection_ahead_m)
            centers.append(line.window(start, num, cfg.centerline_spacing))
            lanes.append(route_lanes)
        return np.stack(centers), lanes

    def propose(self, step: int, observers: Sequence[RouteObserver]) -> PDMResult:
        """Every proposal of every route at ``step``, simulated and scored, and the plan."""
        cfg = self.cfg
        state = odometry_state(observers, step, self.params, cfg.dt)
        size = (float(observers[0].ego.length), float(observers[0].ego.width))
        offsets = np.asarray(cfg.lateral_offsets, dtype=np.float64)
        fastest = max(cfg.top_speed, float(state.speed.max()))
        reach = fastest * cfg.lookahead_s  # the corridor's length
        num = int(np.ceil((reach + size[0]) / cfg.centerline_spacing)) + 1
        centers, lanes = self._centerlines(observers, step, state.xy, num)
        cum = np.stack([arc_length(c) for c in centers])
        paths, path_cum = (
            np.stack(x) for x in zip(*(offset_paths(c, offsets) for c in centers), strict=True)
        )
        t = cfg.num_steps
        radius = reach + size[0] + float(np.abs(offsets).max())
        tracks = [o.scenario.agents for o in observers]
        fc = forecast_agents(tracks, step, state.xy, state.yaw, size, radius, t + max(cfg.ttc_steps), cfg.dt)
        bf = box_frenet(fc, centers, cum)
        centre, near, corridor = corridor_boxes(bf, fc.valid, cum, path_cum, offsets, size[1] / 2, reach, t)
        limit, ds = speed_limits(paths, cfg)
        s, v = unroll_idm(cfg, limit, ds, state.speed, centre, near, corridor, bf.v_along[..., :t], size[0])
        num_routes, k, f = s.shape[:3]
        poses = [along_paths(p, c, s_r.reshape(k, -1)) for p, c, s_r in zip(paths, path_cum, s, strict=True)]
        xy = np.stack([p[0] for p in poses]).reshape(num_routes, k * f, t, 2)
        yaw = np.stack([p[1] for p in poses]).reshape(num_routes, k * f, t)
        speed = v.reshape(num_routes, k * f, t)
        simulated = simulate_proposals(state, xy, yaw, speed, cfg.dt, self.params, size)
        # only the boxes the proposals (with their TTC projections) can reach are scored against
        ego_d = np.array([abs(frenet(state.xy[r][None], centers[r], cum[r]).d[0]) for r in range(num_routes)])
        band = float(np.abs(offsets).max()) + ego_d + size[0] + cfg.relevance_margin_m
        travel = fastest * (cfg.horizon_s + max(cfg.ttc_offsets_s)) + cfg.relevance_margin_m
        keep = relevant_boxes(bf, fc.valid, band, size[0] + cfg.relevance_margin_m, travel)
        maps = [o.scenario.map for o in observers]
        scores = score_proposals(maps, lanes, centers, simulated, select_agents(fc, keep), cfg)
        best = self._choose(scores.total, k, f)
        keyframes = round(KEYFRAME_DT / cfg.dt) * np.arange(1, FUTURE_FRAMES + 1)
        plan = np.stack(
            [to_ego(xy[r, best[r], keyframes], state.xy[r], float(state.yaw[r])) for r in range(num_routes)]
        )
        return PDMResult(paths, xy, speed, simulated, scores, best, plan)

    def _choose(self, total: np.ndarray, k: int, f: int) -> np.ndarray:
        """(R,) the proposal to drive per route from the scores ``total`` (R, K F) (see the module
        docstring, step 6)."""
        fraction = np.tile(np.asarray(self.cfg.speed_limit_fractions), k)
        offset = np.abs(np.repeat(np.asarray(self.cfg.lateral_offsets), f))
        preference = np.lexsort((offset, -fraction))  # most preferred first
        best = total.max(-1, keepdims=True)
        tied = total >= best - self.cfg.tie_tolerance
        choice = preference[tied[:, preference].argmax(-1)]
        return np.where(best[:, 0] > 0, choice, np.lexsort((fraction, offset))[0])
