"""Decision samples: key frames where the route's next junction is near, offers a choice of
exits, and the ego has not yet committed to one; with the exits, to test whether a planner reads
the route.

**What the label reads**: the route (``Route.lanes``, ``Route.polyline``), the lane graph and the
ego's track up to t0 (its position, heading history and speed at t0, the ego status); never the
ego's future. In ScenarioNet scenes the route *is* the logged drive of the whole scene (future
included, :mod:`ntt.scenario.scenarionet`), as for ``nav_path``: there the route's exit is the
exit the ego took.

``decision`` is True at t0 when all of (settings: :class:`~ntt.sample.config.DecisionConfig`):

(a) reach: the route's next junction (the first of
    :func:`~ntt.scenario.route_junctions.route_junctions` whose exit lies ahead of the ego) is
    within reach in 3 s: d <= max(v, ``speed_floor``) * 3 s - ``entry_depth``, where d =
    ``entry_s`` - s_ego is the distance along the route polyline from the ego's projection on it
    (the nearest point of a segment heading within 90 deg of the ego's yaw) to the junction's
    entry, and v the ego speed at t0 (``ego_status[0]``): at that speed the ego would be
    ``entry_depth`` m inside the junction after 3 s;
(b) choice: the junction offers at least two legal exits to the approach road;
(c) not committed: d > 0 (the ego centre is not yet past the entry) and the ego's heading
    changed by less than ``max_history_turn_deg`` over the history: max over the history key
    frames t of |yaw(t) - yaw(t0)|.

The exits of a decision sample, the route's exit first (exit 0), then the others as
``route_junctions`` orders them:

``exit_nav`` (X, m + 1, 2)
    the navigation path through each exit. Exit 0's is ``nav_path`` itself. Another exit's is
    made as ``nav_path`` is (:mod:`ntt.sample.navigation`): the road-level path of the route up
    to the road-level point nearest the junction entry (the splice), continued by the
    road-level path of the movement into that exit (from ``approach_m`` before the junction on
    the approach lane it leaves, its connectors, then its exit road), with the same noise draw
    (:func:`~ntt.sample.navigation.reroute`) and the same start point as ``nav_path``. Its
    points before the splice are ``nav_path``'s. The movement is the one leaving the
    approach-road lane whose end is nearest the route's approach lane's end (the route's own
    lane where it can).
``exit_lanes`` (K, P, 2), ``exit_lane_exit`` (K,) int64
    every legal movement's lane: its connectors, then ``exit_lane_m`` along its exit road
    (:func:`~ntt.scenario.lane_graph.follow_lanes`), resampled to P = ``exit_lane_points``
    points evenly along the arc; and the exit (row of ``exit_nav``) it leads into.

Other samples have X = K = 0. Everything is in the ego frame at t0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT, to_ego
from ntt.geometry import arc_length, distinct_points, interpolate_at, resample_count
from ntt.sample.config import DecisionConfig, NavConfig
from ntt.sample.navigation import NavigationRoute, nav_path_from, reroute, road_level_path
from ntt.scenario.lane_graph import follow_lanes
from ntt.scenario.route_junctions import Movement, RouteJunction, route_junctions
from ntt.scenario.schema import MapData, Route, Scenario

HORIZON_S = FUTURE_FRAMES * KEYFRAME_DT  # the reach horizon: the sample's future (3 s)


@dataclass
class JunctionExits:
    """The exits of one route junction (global frame): navs, per exit, its navigation route
    (exit 0: the route's own); lanes (K, P, 2), every movement's lane; lane_exit (K,) int64."""

    navs: list[NavigationRoute]
    lanes: np.ndarray
    lane_exit: np.ndarray


@dataclass
class DecisionContext:
    """Per scenario: the route's junctions and polyline, and the exits of a junction once a key
    frame needs them (:meth:`exits`)."""

    scn: Scenario
    nav: NavigationRoute
    nav_cfg: NavConfig
    cfg: DecisionConfig
    nav_rng: Callable[[], np.random.Generator]  # a generator in the state that drew nav's noise
    junctions: list[RouteJunction]
    poly: np.ndarray
    _exits: dict[int, JunctionExits | None] = field(default_factory=dict)

    @classmethod
    def build(
        cls,
        scn: Scenario,
        nav: NavigationRoute,
        nav_cfg: NavConfig,
        cfg: DecisionConfig,
        nav_rng: Callable[[], np.random.Generator],
    ) -> DecisionContext:
        junctions = route_junctions(scn.route, scn.map, cfg.route_offset_m)
        return cls(
            scn, nav, nav_cfg, cfg, nav_rng, junctions, np.asarray(scn.route.polyline, dtype=np.float64)
        )

    def next_junction(self, s_ego: float, speed: float, history_yaw: np.ndarray) -> int | None:
        """The index of the route junction that makes the key frame a decision sample (rules
        (a) - (c) of the module docstring; ``history_yaw`` (H,) rad in the t0 ego frame), or None."""
        ahead = [j for j, jn in enumerate(self.junctions) if jn.exit_s > s_ego]
        if not ahead:
            return None
        jn = self.junctions[ahead[0]]
        d = jn.entry_s - s_ego
        reach = max(speed, self.cfg.speed_floor) * HORIZON_S - self.cfg.entry_depth
        turned = float(np.abs(history_yaw).max()) >= np.radians(self.cfg.max_history_turn_deg)
        return ahead[0] if 0.0 < d <= reach and len(jn.exits) >= 2 and not turned else None

    def exits(self, j: int) -> JunctionExits | None:
        """The exits of junction ``j`` (None where the navigation path cannot be spliced at its
        entry: an entry at the route's first road-level point)."""
        if j not in self._exits:
            self._exits[j] = self._build_exits(self.junctions[j])
        return self._exits[j]

    def _build_exits(self, jn: RouteJunction) -> JunctionExits | None:
        m = self.scn.map
        splice = int(np.argmin(np.linalg.norm(self.nav.road - jn.entry_xy, axis=1)))
        if not 0 < splice < len(self.nav.road) - 1:
            return None
        navs = [self.nav]
        route_end = np.asarray(m.lanes[jn.approach[0]][-1], dtype=np.float64)
        for ex in jn.exits[1:]:
            mv = min(ex.movements, key=lambda mv: float(np.linalg.norm(m.lanes[mv.source][-1] - route_end)))
            road = road_level_path(self._movement_route(mv), m, self.nav_cfg)
            j = int(np.argmin(np.linalg.norm(road - self.nav.road[splice], axis=1)))
            navs.append(reroute(self.nav, splice, road[j + 1 :], self.nav_cfg, self.nav_rng()))
        lanes, lane_exit = [], []
        for x, ex in enumerate(jn.exits):
            for mv in ex.movements:
                lanes.append(
                    resample_count(movement_lane(m, mv, self.cfg.exit_lane_m), self.cfg.exit_lane_points)
                )
                lane_exit.append(x)
        return JunctionExits(navs, np.stack(lanes), np.array(lane_exit, dtype=np.int64))

    def _movement_route(self, mv: Movement) -> Route:
        """A route along movement ``mv``: ``approach_m`` of the lane it leaves, its connectors,
        then its exit road for as far as a navigation path looks ahead (+ ``approach_m``)."""
        m = self.scn.map
        src = np.asarray(m.lanes[mv.source], dtype=np.float64)
        cum = arc_length(src)
        start = max(cum[-1] - self.cfg.approach_m, 0.0)
        tail = np.concatenate([interpolate_at(src, [start]), src[cum > start]])
        ahead = (self.nav_cfg.num_points + 1) * self.nav_cfg.spacing + self.cfg.approach_m
        out, used = follow_lanes(m.lanes, m.lane_successors, mv.exit_lane, m.lanes[mv.exit_lane][0], ahead)
        parts = [tail, *(np.asarray(m.lanes[c], np.float64) for c in mv.connectors), out]
        return Route(
            lanes=[mv.source, *mv.connectors, *used], polyline=distinct_points(np.concatenate(parts))
        )

    def sample_keys(
        self, j: int | None, origin: np.ndarray, yaw: float, nav_path: np.ndarray, nav_at: int
    ) -> dict[str, np.ndarray]:
        """``decision``, ``exit_nav``, ``exit_lanes``, ``exit_lane_exit`` of the key frame at
        pose (origin, yaw) whose ``nav_path`` (m + 1, 2) starts at route point ``nav_at``; ``j``:
        :meth:`next_junction`'s answer."""
        ex = None if j is None else self.exits(j)
        if ex is None:
            return empty_exits(len(nav_path), self.cfg.exit_lane_points)
        n = len(nav_path) - 1
        paths = [nav_path] + [nav_path_from(nav, nav_at, origin, yaw, n) for nav in ex.navs[1:]]
        return {
            "decision": np.array(True),
            "exit_nav": np.stack(paths).astype(np.float32),
            "exit_lanes": to_ego(ex.lanes, origin, yaw).astype(np.float32),
            "exit_lane_exit": ex.lane_exit,
        }


def movement_lane(m: MapData, mv: Movement, after_m: float) -> np.ndarray:
    """The lane (N, 2) of a movement: its connectors, then ``after_m`` m along its exit road."""
    exit_lane = np.asarray(m.lanes[mv.exit_lane], dtype=np.float64)
    out = follow_lanes(m.lanes, m.lane_successors, mv.exit_lane, exit_lane[0], after_m)[0]
    return distinct_points(
        np.concatenate([*(np.asarray(m.lanes[c], np.float64) for c in mv.connectors), out])
    )


def empty_exits(nav_points: int, lane_points: int) -> dict[str, np.ndarray]:
    """The decision keys of a sample that is not a decision sample (X = K = 0)."""
    return {
        "decision": np.array(False),
        "exit_nav": np.zeros((0, nav_points, 2), dtype=np.float32),
        "exit_lanes": np.zeros((0, lane_points, 2), dtype=np.float32),
        "exit_lane_exit": np.zeros(0, dtype=np.int64),
    }


def route_positions(poly: np.ndarray, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Arc lengths (S,) along ``poly`` (R, 2) of the projections of poses (xy (S, 2), yaw (S,)):
    onto the nearest segment heading within 90 deg of the pose's yaw (any segment where none does)."""
    a, ab = poly[:-1], np.diff(poly, axis=0)
    ab2 = np.maximum((ab**2).sum(1), 1e-12)
    rel = xy[:, None] - a[None]  # (S, R - 1, 2)
    t = np.clip((rel * ab).sum(-1) / ab2, 0.0, 1.0)
    d = np.linalg.norm(rel - t[..., None] * ab, axis=-1)
    forward = ab @ np.stack([np.cos(yaw), np.sin(yaw)]) > 0  # (R - 1, S)
    d = np.where(forward.T | ~forward.any(0)[:, None], d, np.inf)
    k = np.argmin(d, axis=1)
    rows = np.arange(len(xy))
    return arc_length(poly)[k] + t[rows, k] * np.sqrt(ab2[k])
