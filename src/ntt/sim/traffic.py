"""The traffic of a simulated route: the other agents' state at every step, given the ego's box.

Each route has one traffic object built from its logged scenario's agents (the procedural world's
expert drive among its traffic). Its ``tracks`` (A, T) start as a copy of the log; ``step(t, ego)``
writes every agent's xy, yaw, vel and valid at step t + 1, in place (the simulation's observers
hold the same arrays and read steps <= t + 1). Steps up to ``start`` are the log; steps are
called in order, ``start``, ``start + 1``, ...

- ``sim.traffic=log`` (:class:`LogTraffic`): every agent replays the log, nuPlan's CLS-NR.
- ``sim.traffic=reactive`` (:class:`ReactiveTraffic`): moving vehicles react to the ego, nuPlan's
  CLS-R with a log-following IDM (see the class).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.schema import MapData, Tracks
from ntt.sim.traffic_idm import ReactiveConfig, desired_gap
from ntt.sim.traffic_leaders import Boxes, Followers, leader_accel
from ntt.sim.traffic_paths import SAME_POINT, has_path, logged_paths
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH, VEHICLE

__all__ = ["TRAFFIC", "EgoBox", "LogTraffic", "ReactiveConfig", "ReactiveTraffic"]


@dataclass
class EgoBox:
    """The simulated ego at one step: xy (2,) box centre (m, global), yaw (rad), speed along the
    heading (m/s), box length x width (m)."""

    xy: np.ndarray
    yaw: float
    speed: float
    length: float = EGO_LENGTH
    width: float = EGO_WIDTH


class LogTraffic:
    """``sim.traffic=log``: every agent replays the log (nuPlan's CLS-NR), whatever the ego does.

    Args:
        log: the logged agents (A, T); copied, never changed.
        map: the route's map (unused by the replay and by the log-following reactive traffic).
        start: the first simulated step; steps <= start are the log.
        cfg: the reactive traffic's settings (unused by the replay).
    """

    def __init__(self, log: Tracks, map: MapData, start: int, cfg: ReactiveConfig | None = None) -> None:
        n_a, n_t = log.valid.shape
        shapes = {"xy": (n_a, n_t, 2), "yaw": (n_a, n_t), "vel": (n_a, n_t, 2)}
        for name, shape in shapes.items():
            if getattr(log, name).shape != shape:
                raise ValueError(f"tracks.{name} has shape {getattr(log, name).shape}, expected {shape}")
        if not 0 <= start < n_t:
            raise ValueError(f"start must be a step of the log in [0, {n_t - 1}], got {start}")
        self.tracks = Tracks(
            log.xy.astype(np.float64),
            log.yaw.astype(np.float64),
            log.vel.astype(np.float64),
            log.length.astype(np.float64),
            log.width.astype(np.float64),
            log.cls.copy(),
            log.valid.copy(),
            list(log.ids),
        )
        self.map = map
        self.start = start
        self.cfg = cfg or ReactiveConfig()
        self.t = start  # the next step to run

    def step(self, t: int, ego: EgoBox) -> None:
        """Write the agents' state at step t + 1 (the log's: nothing to write)."""
        self._advance(t)

    def _advance(self, t: int) -> None:
        if t != self.t:
            raise ValueError(f"step({t}) out of order: the next step is {self.t} (from start = {self.start})")
        if t + 1 >= self.tracks.valid.shape[1]:
            raise ValueError(f"step({t}) writes step {t + 1}, past the log's last step")
        self.t = t + 1


class ReactiveTraffic(LogTraffic):
    """``sim.traffic=reactive``: log-following IDM vehicles; everything else replays the log.

    Each moving vehicle (class vehicle, logged speed reaching ``static_speed`` at some step) keeps
    its logged path (its logged centres, arc-length parameterized, extended straight past the last
    one: :mod:`.traffic_paths`) and moves along it by the IDM (:mod:`.traffic_idm`):

    - free road: the vehicle tracks its logged progress. On its log it takes the log's next state
      exactly; delayed by d it aims at the logged speed plus ``sqrt(2 b d)`` (closing in on its
      log at the comfortable deceleration b), at most its highest logged speed, with the IDM's
      maximum acceleration (or the log's own, where that is harder); it never runs ahead of its
      log: its progress is capped at the logged one, and on reaching it it is back on its log;
    - interaction: the IDM+ term for every leader, a box in the corridor along its path ahead
      (:mod:`.traffic_leaders`): the ego, other moving vehicles (reactive ones where they are
      simulated), pedestrians, cyclists. Two agents both on their logs do not interact: the log is
      their joint drive, free of conflicts; the ego is always a possible leader;
    - acceleration: the lower of the two, at least ``-max_decel``; yaw the path's tangent,
      velocity speed x tangent. A vehicle off its log is written where it is simulated; one on it,
      as logged; at the log's invalid steps it is invalid (its state moves on along its path).

    Parked cars (static vehicles), pedestrians, cyclists and static objects replay the log, as
    nuPlan's CLS-R replays pedestrians and static objects; static agents are nobody's leader.

    How it differs from nuPlan's IDM agents (``nuplan/planning/simulation/observation/idm/``), and
    why: nuPlan snaps the vehicles of the first iteration onto the nearest lane, lets them follow
    the lane graph (the straightest successor, stopping at red lights) at a fixed target speed
    (the lane's speed limit, else 10 m/s), drops those beyond 100 m of the ego and never adds a
    vehicle that appears later. The procedural log already encodes the traffic's logic (junction
    reservations and priorities, yielding to pedestrians at crossings, lane choices, speeds);
    lane-graph IDM agents would discard it and, on towns without traffic lights, run into each
    other at junctions. Following the logged path at no more than the logged progress keeps that
    logic (a vehicle reaches no point earlier than it did in the log) and reacts only where the
    simulated drive departs from the log. Every vehicle is simulated from its first logged step,
    wherever it is (a vehicle far from the ego stays on its log at little cost).
    """

    def __init__(self, log: Tracks, map: MapData, start: int, cfg: ReactiveConfig | None = None) -> None:
        super().__init__(log, map, start, cfg)
        cfg, tr = self.cfg, self.tracks
        speed = np.where(tr.valid, np.linalg.norm(tr.vel, axis=-1), 0.0)
        self._static = speed.max(1, initial=0.0) < cfg.static_speed
        moving = (tr.cls == VEHICLE) & ~self._static
        agents = np.array([a for a in np.flatnonzero(moving).tolist() if has_path(tr, a)], dtype=np.int64)
        top = float(speed[agents].max(initial=0.0))
        lookahead = cfg.lookahead_min + float(desired_gap(np.array(top), np.array(0.0), cfg))
        extension = lookahead + float(tr.length[agents].max(initial=0.0)) + cfg.path_spacing
        self.paths = logged_paths(tr, agents, extension, cfg.path_spacing)
        p = self.paths
        self._s = p.progress[:, start].copy()  # (V,) simulated progress (m), where live
        self._v = p.speed[:, start].copy()  # (V,) simulated speed (m/s)
        self._live = (p.first <= start) & (start <= p.last)  # (V,) inside the logged span

    def step(self, t: int, ego: EgoBox) -> None:
        """Write the agents' state at step t + 1, given the ego's box at step t."""
        self._advance(t)
        cfg, p, tr = self.cfg, self.paths, self.tracks
        on_log = p.progress[:, t] - self._s <= cfg.on_log_tolerance
        rows = np.flatnonzero(self._live & (t + 1 <= p.last))
        s, v, agent = self._s[rows], self._v[rows], p.agent[rows]
        target, v_log = p.progress[rows, t + 1], p.speed[rows, t + 1]
        accel = np.maximum(cfg.accel_max, (v_log - p.speed[rows, t]) / cfg.dt)
        fol = Followers(rows, agent, s, v, tr.length[agent], tr.width[agent], accel, on_log[rows])
        a_lead = leader_accel(p, fol, self._boxes(t, ego, on_log), cfg)
        delay = p.progress[rows, t] - s
        v_free = np.minimum(
            v_log + np.sqrt(2.0 * cfg.decel_max * delay), np.maximum(p.top_speed[rows], v_log)
        )
        a = np.maximum(np.minimum(np.minimum((v_free - v) / cfg.dt, accel), a_lead), -cfg.max_decel)
        v_raw = v + a * cfg.dt
        v_new = np.maximum(v_raw, 0.0)
        travel = np.where(v_raw < 0, v * v / (2.0 * np.maximum(-a, 1e-9)), (v + v_new) / 2 * cfg.dt)
        s_new = s + travel
        back = s_new >= target - SAME_POINT  # back on the log (or still on it)
        s_new, v_new = np.where(back, target, s_new), np.where(back, v_log, v_new)
        self._s[rows], self._v[rows] = s_new, v_new
        write = ~back & tr.valid[agent, t + 1]
        xy, tan = p.at(rows[write], s_new[write])
        tr.xy[agent[write], t + 1] = xy
        tr.yaw[agent[write], t + 1] = np.arctan2(tan[:, 1], tan[:, 0])
        tr.vel[agent[write], t + 1] = v_new[write, None] * tan
        enter = p.first == t + 1  # appears in the log: starts at its logged state
        self._s[enter], self._v[enter] = p.progress[enter, t + 1], p.speed[enter, t + 1]
        self._live = (self._live & (t + 1 <= p.last)) | enter

    def _boxes(self, t: int, ego: EgoBox, on_log: np.ndarray) -> Boxes:
        """The possible leaders at step t: the valid moving agents (at their state at t) and the ego."""
        tr = self.tracks
        idx = np.flatnonzero(tr.valid[:, t] & ~self._static)
        agent_on_log = np.ones(tr.num_agents, bool)
        agent_on_log[self.paths.agent] = on_log
        heading = np.array([np.cos(ego.yaw), np.sin(ego.yaw)])
        return Boxes(
            xy=np.concatenate([tr.xy[idx, t], np.asarray(ego.xy, np.float64).reshape(1, 2)]),
            yaw=np.append(tr.yaw[idx, t], ego.yaw),
            length=np.append(tr.length[idx], ego.length),
            width=np.append(tr.width[idx], ego.width),
            vel=np.concatenate([tr.vel[idx, t], (ego.speed * heading)[None]]),
            on_log=np.append(agent_on_log[idx], False),
            agent=np.append(idx, -1),
        )


TRAFFIC: dict[str, type[LogTraffic]] = {"log": LogTraffic, "reactive": ReactiveTraffic}
