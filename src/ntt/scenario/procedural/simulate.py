"""The traffic simulation at ``dt`` (10 Hz): vehicle 0 is the ego.

Each vehicle follows its path with the IDM (desired speed: the speed envelope of curves and
speed limits, here or a little ahead, the lower: it brakes early and speeds up only out of a
curve). Its gap is the smallest of
- the nearest vehicle ahead on any lane of its path (vehicles occupy every lane their box
  overlaps, so a vehicle changing lanes is seen in both);
- a stop line before its next junction connector while its request is not granted: a vehicle
  requests the connector when its headway plus stopping distance plus ``request_margin``
  reaches the stop line; requests are served first come first served (those for
  ``SimInput.priority`` connectors first) and granted only if no
  conflicting connector is held (by a vehicle that has not yet left the shared zone) or
  requested earlier, and only if the exit has room for the vehicle and no pedestrian holds a
  crossing on the way through (no blocking the box);
  a reservation is held until the rear clears the connector;
- a stop line before a crossing with a pedestrian on it or about to step on it (unless the
  vehicle cannot stop any more; pedestrians do not step onto a crossing that a vehicle is
  committed to, i.e. within its comfortable stopping distance or on it);
- for the ego, the start of its next lane change while the target lane has no safe gap.

Implementation: with ~30 vehicles numpy's per-call overhead dominates, so only the IDM update
(the same arithmetic for every vehicle) is vectorized. Everything sparse is plain Python, kept
by events: lane occupancy and the next connector (:mod:`.occupancy`) change only when a box
passes a lane end; pedestrians interact only at their gates (:mod:`.crossings`); reservations
are handled only for the few vehicles near their stop lines. A vehicle whose path has ended
(or a disabled one) is invisible to the others; its state at invalid steps is arbitrary.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from functools import partial

import numpy as np

from ntt.scenario.procedural.crossings import Passages, Walkers
from ntt.scenario.procedural.occupancy import EVENT_SLACK, INF, LaneOccupancy
from ntt.scenario.procedural.paths import LaneEntries, PathSet
from ntt.scenario.procedural.reservations import Reservations
from ntt.scenario.procedural.style import TrafficConfig
from ntt.scenario.procedural.town import Town

LOOKAHEAD_ENTRIES = 4  # lanes ahead searched for a leader
V0_PREVIEW = 1.0  # the desired speed: the envelope here or this many seconds ahead, the lower (s)
RELEASE_MARGIN = 1.0  # a reservation is released this far after the rear leaves the connector (m)
ROOM_MIN_SPEED = 3.0  # a leader slower than this (m/s) must have left room behind the connector


@dataclass
class SimInput:
    paths: PathSet  # vehicles (V); 0 = ego
    entries: LaneEntries
    s0: np.ndarray
    v0: np.ndarray
    v_env: np.ndarray  # (V, N) speed envelope on the path grid
    length: np.ndarray
    accel: np.ndarray  # IDM a (V,)
    max_decel: np.ndarray  # (V,)
    enabled: np.ndarray  # (V,) bool; disabled vehicles never appear
    lc_start: np.ndarray  # ego lane changes (see EgoPlan)
    lc_lane: np.ndarray
    lc_off: np.ndarray
    ped_paths: PathSet | None
    ped_speed: np.ndarray
    ped_spawn: np.ndarray
    ped_crossing: np.ndarray
    ped_gate: np.ndarray
    ped_gate_end: np.ndarray
    ped_enabled: np.ndarray
    priority: frozenset[int] = frozenset()  # connector lanes whose junction requests rank first


@dataclass
class SimResult:
    s: np.ndarray  # (T, V) arc length (m)
    v: np.ndarray  # (T, V) speed (m/s)
    alive: np.ndarray  # (T, V)
    ped_s: np.ndarray  # (T, P)
    ped_valid: np.ndarray  # (T, P)


def simulate(town: Town, x: SimInput, cfg: TrafficConfig, steps: int, stop_back: float) -> SimResult:
    """Run ``steps`` steps (the first is the initial state); ``stop_back``: distance of junction
    stop lines before the connector start (m)."""
    if (x.s0 < 0).any():
        raise ValueError("initial arc lengths s0 must be >= 0")
    dt, b = cfg.dt, cfg.comfort_decel
    n_v, ent, hl = len(x.s0), x.entries, x.length / 2
    is_conn = (ent.lane >= 0) & town.map.lane_is_connector[np.maximum(ent.lane, 0)]
    lanes = LaneOccupancy(ent, is_conn, hl, LOOKAHEAD_ENTRIES, RELEASE_MARGIN, stop_back)
    junctions = Reservations(town.conflict, town.clear, n_v, x.priority)
    passages = Passages(town, ent, hl, x.max_decel, b, dt)
    ped_length = x.ped_paths.length if x.ped_paths is not None else np.zeros(0)
    walkers = Walkers(
        ped_length,
        x.ped_speed,
        x.ped_spawn,
        x.ped_enabled,
        x.ped_crossing,
        x.ped_gate,
        x.ped_gate_end,
        steps,
        dt,
    )
    hl_l, length_l, min_gap = hl.tolist(), x.length.tolist(), cfg.min_gap
    ends, conn_entry = lanes.ends, lanes.conn_entry
    lc_start, lc_lane, lc_off = x.lc_start.tolist(), x.lc_lane.tolist(), x.lc_off.tolist()
    two_sqrt_ab, neg_max_decel = 2 * np.sqrt(x.accel * b), -x.max_decel
    n_grid = x.v_env.shape[1]
    env = np.maximum(x.v_env, 0.5).ravel()  # the desired speed, at least 0.5 m/s
    env_row = np.arange(n_v) * n_grid
    s, v, alive = x.s0.astype(np.float64).copy(), x.v0.astype(np.float64).copy(), x.enabled.copy()
    end_s = np.where(alive, x.paths.length - hl - EVENT_SLACK, INF)  # a path may end from here on
    for i in np.flatnonzero(alive).tolist():
        lanes.advance(i, s[i] + hl[i], s[i] - hl[i])
    rows_s, rows_v, rows_alive = [], [], []
    for t in range(steps):
        rows_s.append(s)
        rows_v.append(v)
        rows_alive.append(alive)  # replaced, never changed in place
        if t == steps - 1:
            break
        front = s + hl
        s_l, v_l = s.tolist(), v.tolist()
        for i in np.flatnonzero(s >= lanes.next_s).tolist():
            if lanes.advance(i, s_l[i] + hl_l[i], s_l[i] - hl_l[i]):
                junctions.release(i)
        held = walkers.step(t, partial(passages.committed, alive=alive, s=s_l, v=v_l))
        stop_c = passages.stops(held, alive, s_l, v_l) if held else {}
        gaps, leads = lanes.leaders(s_l, v_l)
        vh, vv = v * cfg.headway, v * v
        d_stop = lanes.stop_j - front
        want = np.flatnonzero(junctions.free & (d_stop < vh + vv / (2 * b) + cfg.request_margin)).tolist()
        blocked = []
        for i in want:  # no room behind the connector (unless the leader moves on), a held crossing
            end = ends[i][conn_entry[i]]
            room = s_l[i] + hl_l[i] + gaps[i] - end > length_l[i] + min_gap
            blocked.append(
                (not room and leads[i] < ROOM_MIN_SPEED) or (i in stop_c and stop_c[i] < end + length_l[i])
            )
        waiting = junctions.serve(t, want, d_stop[want].tolist(), blocked, lanes, s_l)
        stop = np.full(n_v, INF)
        stop[waiting] = lanes.stop_j[waiting]
        for i, sc in stop_c.items():
            stop[i] = min(stop[i], sc)
        if lc_start and alive[0]:
            k = bisect_right(lc_start, s_l[0])
            if k < len(lc_start) and not _lane_change_gap(lanes, lc_lane[k], lc_off[k], s_l, v_l, cfg):
                stop[0] = min(stop[0], lc_start[k] + hl_l[0])
        # IDM
        gap, v_lead = np.array(gaps), np.array(leads)
        k_here = np.minimum((s * (1.0 / x.paths.ds)).astype(np.int64), n_grid - 1)
        k_env = np.minimum(((s + V0_PREVIEW * v) * (1.0 / x.paths.ds)).astype(np.int64), n_grid - 1)
        v0 = np.minimum(env[env_row + k_here], env[env_row + k_env])
        free = x.accel * (1 - (v / v0) ** 4)
        over = v > v0
        if over.any():
            free = np.where(over, -np.minimum(b, 2.0 * (v - v0)), free)
        s_star = cfg.min_gap + np.maximum(0.0, vh + v * (v - v_lead) / two_sqrt_ab)
        s_stop = cfg.stop_gap + vh + vv / two_sqrt_ab
        # max of the squared gap ratios, squared after the max (the same: squaring is monotone)
        ratio = np.maximum(s_star / np.maximum(gap, 0.1), s_stop / np.maximum(stop - front, 0.1))
        acc = np.minimum(np.maximum(free - x.accel * (ratio * ratio), neg_max_decel), x.accel)
        v_new = v + acc * dt
        v_pos = np.maximum(v_new, 0.0)
        travel = (v + v_pos) / 2 * dt
        stopped = v_new < 0
        if stopped.any():  # comes to a halt within the step
            travel = np.where(stopped, vv / (2 * np.maximum(-acc, 1e-9)), travel)
        s, v = s + travel, v_pos
        if (s >= end_s).any():  # near a path end: the exact test
            ended = alive & ~(s + hl < x.paths.length)
            for i in np.flatnonzero(ended).tolist():
                lanes.leave(i)
                junctions.release(i)
            alive = alive & ~ended
            end_s = np.where(alive, end_s, INF)
    return SimResult(np.array(rows_s), np.array(rows_v), np.array(rows_alive), walkers.ped_s, walkers.valid)


def _lane_change_gap(
    lanes: LaneOccupancy, target: int, target_off: float, s: list[float], v: list[float], cfg: TrafficConfig
) -> bool:
    """Does the ego (vehicle 0) have a safe gap on lane ``target`` (entered at path arc length
    offset ``target_off``): behind it, headway plus the difference of braking distances; ahead,
    half a second of the ego's travel (both plus ``min_gap``)?"""
    s0, v0, h0 = s[0], v[0], lanes.hl[0]
    for o, _, off, ho in lanes.on_lane(target):
        if o == 0:
            continue
        p, vo = target_off + (s[o] - off), v[o]
        clear = abs(p - s0) - h0 - ho
        if p < s0:
            need = cfg.min_gap + vo * cfg.headway + max(vo * vo - v0**2, 0.0) / (2 * cfg.comfort_decel)
        else:
            need = cfg.min_gap + 0.5 * v0
        if clear < need:
            return False
    return True
