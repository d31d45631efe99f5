"""The traffic simulation at ``dt`` (10 Hz), vectorized over agents: vehicle 0 is the ego.

Each vehicle follows its path with the IDM (desired speed: the curvature speed envelope a little
ahead). Its gap is the smallest of
- the nearest vehicle ahead on any lane of its path (vehicles occupy every lane their box
  overlaps, so a vehicle changing lanes is seen in both);
- a stop line before its next junction connector while its request is not granted: a vehicle
  requests the connector when its headway plus stopping distance plus ``request_margin``
  reaches the stop line; requests are served first come first served and granted only if no
  conflicting connector is held (by a vehicle that has not yet left the shared zone) or
  requested earlier, and only if the exit has room for the vehicle and no pedestrian holds a
  crossing on the way through (no blocking the box);
  a reservation is held until the rear clears the connector;
- a stop line before a crossing with a pedestrian on it or about to step on it (unless the
  vehicle cannot stop any more; pedestrians do not step onto a crossing that a vehicle is
  committed to, i.e. within its comfortable stopping distance or on it);
- for the ego, the start of its next lane change while the target lane has no safe gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.data.procedural.paths import LaneEntries, PathSet
from ntt.data.procedural.style import TrafficConfig
from ntt.data.procedural.town import Town

LOOKAHEAD_ENTRIES = 4  # lanes ahead searched for a leader
V0_PREVIEW = 1.0  # the desired speed is read this many seconds ahead (s)
RELEASE_MARGIN = 1.0  # a reservation is released this far after the rear leaves the connector (m)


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


@dataclass
class SimResult:
    s: np.ndarray  # (T, V) arc length (m)
    v: np.ndarray  # (T, V) speed (m/s)
    alive: np.ndarray  # (T, V)
    ped_s: np.ndarray  # (T, P)
    ped_valid: np.ndarray  # (T, P)


def _crossing_passages(town: Town, ent: LaneEntries) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V, 2K) crossing id (pad: num_crossings), path arc-length interval of each passage."""
    lane = np.maximum(ent.lane, 0)
    cid = np.where((ent.lane >= 0)[..., None], town.passage_crossing[lane], town.num_crossings)
    a = ent.off[..., None] + town.passage_s0[lane]
    b = ent.off[..., None] + town.passage_s1[lane]
    outside = (b < ent.start[..., None]) | (a > ent.end[..., None])
    cid = np.where(outside, town.num_crossings, cid)
    v = len(lane)
    return cid.reshape(v, -1), a.reshape(v, -1), b.reshape(v, -1)


def simulate(town: Town, x: SimInput, cfg: TrafficConfig, steps: int, stop_back: float) -> SimResult:
    """Run ``steps`` steps (the first is the initial state); ``stop_back``: distance of junction
    stop lines before the connector start (m)."""
    dt, b = cfg.dt, cfg.comfort_decel
    n_v, k_all = x.entries.lane.shape
    vi = np.arange(n_v)
    hl = x.length / 2
    ent = x.entries
    is_conn = (ent.lane >= 0) & town.map.lane_is_connector[np.maximum(ent.lane, 0)]
    conflict = town.conflict
    cp_id, cp_s, cp_e = _crossing_passages(town, ent)
    n_c = town.num_crossings
    sqrt_ab = np.sqrt(x.accel * b)
    s, v, alive = x.s0.astype(np.float64).copy(), x.v0.astype(np.float64).copy(), x.enabled.copy()
    held = -np.ones(n_v, dtype=np.int64)
    req_time = np.full(n_v, np.inf)
    n_p = len(x.ped_speed)
    ped_s = np.zeros(n_p)
    ped_len = x.ped_paths.length if x.ped_paths is not None else np.zeros(0)
    pc = np.where(x.ped_crossing >= 0, x.ped_crossing, n_c)
    out = SimResult(
        np.zeros((steps, n_v)),
        np.zeros((steps, n_v)),
        np.zeros((steps, n_v), bool),
        np.zeros((steps, n_p)),
        np.zeros((steps, n_p), bool),
    )
    kk_base = np.arange(LOOKAHEAD_ENTRIES)
    vc, v3 = vi[:, None], vi[:, None, None]
    inv_ds, n_grid = 1.0 / x.paths.ds, x.v_env.shape[1]
    for t in range(steps):
        ped_active = x.ped_enabled & (t >= x.ped_spawn)
        out.s[t], out.v[t], out.alive[t], out.ped_s[t], out.ped_valid[t] = s, v, alive, ped_s, ped_active
        if t == steps - 1:
            break
        front, rear = s + hl, s - hl
        # who occupies which lane
        occ = alive[:, None] & (front[:, None] > ent.start) & (rear[:, None] < ent.end)
        oi, ok = np.nonzero(occ)
        o_lane, o_q = ent.lane[oi, ok], s[oi] - ent.off[oi, ok]
        # nearest leader on the lanes ahead
        cur = np.minimum((ent.end <= rear[:, None]).sum(1)[:, None] + kk_base, k_all - 1)
        w_lane, w_off, w_start = ent.lane[vc, cur], ent.off[vc, cur], ent.start[vc, cur]
        p = w_off[:, :, None] + o_q
        s3 = s[:, None, None]
        hl_o = hl[oi]
        ahead = (w_lane[:, :, None] == o_lane) & (oi != v3) & (p > s3) & (p >= w_start[:, :, None] - hl_o)
        gap = np.where(ahead, p - s3 - hl[:, None, None] - hl_o, np.inf).reshape(n_v, -1)
        j = gap.argmin(1)
        g_lead = gap[vi, j]
        v_lead = v[oi][j % max(len(oi), 1)] if len(oi) else np.zeros(n_v)
        # pedestrians and crossings
        d_c = cp_s - front[:, None]
        stopping = v * v / (2 * b) + 2 * v * dt + 0.5
        committed = ((d_c < 0) & (cp_e > rear[:, None])) | (
            (d_c >= 0) & (d_c < stopping[:, None]) & (v[:, None] > 0.3)
        )
        busy = np.bincount(cp_id[committed & alive[:, None]], minlength=n_c + 1) > 0
        busy[n_c] = False
        step = x.ped_speed * dt
        waiting = (pc < n_c) & (ped_s <= x.ped_gate) & (ped_s + step > x.ped_gate) & busy[pc]
        ped_s = np.where(ped_active & ~waiting, np.minimum(ped_s + step, ped_len), ped_s)
        near = ped_active & (pc < n_c) & (ped_s >= x.ped_gate - 1.0) & (ped_s <= x.ped_gate_end)
        occupied = np.bincount(pc[near], minlength=n_c + 1) > 0
        occupied[n_c] = False
        can_stop = d_c > (v * v / (2 * x.max_decel))[:, None]
        stop_c = np.where(occupied[cp_id] & can_stop, cp_s - 1.0, np.inf).min(1)
        # junction reservations
        nxt = is_conn & (ent.end + RELEASE_MARGIN > rear[:, None])
        has = nxt.any(1)
        kn = nxt.argmax(1)
        c_next = np.where(has, ent.lane[vi, kn], -1)
        stop_j = ent.start[vi, kn] - stop_back
        held = np.where(held == c_next, held, -1)
        d_stop = stop_j - front
        want = alive & has & (held < 0) & (d_stop < v * cfg.headway + v * v / (2 * b) + cfg.request_margin)
        req_time = np.where(want, np.minimum(req_time, np.where(d_stop < -hl, -np.inf, t)), np.inf)
        if want.any():
            r = np.flatnonzero(want)
            r = r[np.lexsort((d_stop[r], req_time[r]))]
            cr = c_next[r]
            blocked = np.tril(conflict[cr[:, None], cr], -1).any(1)
            h = np.flatnonzero((held >= 0) & alive)
            if len(h):
                # a holder blocks until its rear has left the zone it shares with the request
                q_rear = rear[h] - ent.off[h, kn[h]]
                zone = town.clear[held[h][None, :], cr[:, None]]
                blocked |= (conflict[cr[:, None], held[h]] & (q_rear < zone)).any(1)
            # do not enter the junction without room behind the connector for the whole vehicle
            room = front[r] + g_lead[r] - ent.end[r, kn[r]] > x.length[r] + cfg.min_gap
            blocked |= ~room & (v_lead[r] < 3.0)
            # nor while a pedestrian holds the way through it
            blocked |= stop_c[r] < ent.end[r, kn[r]] + x.length[r]
            held[r[~blocked]] = cr[~blocked]
        stop = np.minimum(np.where(want & (held != c_next), stop_j, np.inf), stop_c)
        # the ego's lane change waits for a gap
        if len(x.lc_start) and alive[0]:
            k = int(np.searchsorted(x.lc_start, s[0], side="right"))
            if k < len(x.lc_start):
                sel = (o_lane == x.lc_lane[k]) & (oi != 0)
                pj, vj, hj = x.lc_off[k] + o_q[sel], v[oi[sel]], hl[oi[sel]]
                clear = np.abs(pj - s[0]) - hl[0] - hj
                need = np.where(
                    pj < s[0],
                    cfg.min_gap + vj * cfg.headway + np.maximum(vj**2 - v[0] ** 2, 0) / (2 * b),
                    cfg.min_gap + 0.5 * v[0],
                )
                if (clear < need).any():
                    stop[0] = min(stop[0], x.lc_start[k] + hl[0])
        # IDM
        k_env = np.minimum(((s + V0_PREVIEW * v) * inv_ds).astype(np.int64), n_grid - 1)
        v0 = np.maximum(x.v_env[vi, np.maximum(k_env, 0)], 0.5)
        free = np.where(v <= v0, x.accel * (1 - (v / v0) ** 4), -np.minimum(b, 2.0 * (v - v0)))
        s_star = cfg.min_gap + np.maximum(0.0, v * cfg.headway + v * (v - v_lead) / (2 * sqrt_ab))
        term_l = (s_star / np.maximum(g_lead, 0.1)) ** 2
        s_stop = cfg.stop_gap + v * cfg.headway + v * v / (2 * sqrt_ab)
        term_s = (s_stop / np.maximum(stop - front, 0.1)) ** 2
        acc = np.clip(free - x.accel * np.maximum(term_l, term_s), -x.max_decel, x.accel)
        v_new = v + acc * dt
        travel = np.where(
            v_new < 0, v * v / (2 * np.maximum(-acc, 1e-9)), (v + np.maximum(v_new, 0)) / 2 * dt
        )
        s, v = s + travel, np.maximum(v_new, 0.0)
        alive &= s + hl < x.paths.length
    return out
