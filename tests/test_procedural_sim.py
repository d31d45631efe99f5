"""The simulation's event-driven parts against slow references and hand-worked cases: lane
occupancy, leaders and next connectors (:mod:`ntt.scenario.procedural.occupancy`), junction
reservations (:mod:`.reservations`), pedestrians at crossings (:mod:`.crossings`)."""

from __future__ import annotations

import numpy as np
import pytest

from ntt.scenario.procedural.crossings import Walkers
from ntt.scenario.procedural.occupancy import LaneOccupancy
from ntt.scenario.procedural.paths import chain_lanes, stack_entries
from ntt.scenario.procedural.reservations import Reservations

RELEASE, STOP_BACK, LOOKAHEAD = 1.0, 4.0, 4


def _brute(ent, is_conn, s, alive, hl):
    """Occupancy, leaders and next connector recomputed from scratch (dense, like a vectorized
    scan over every vehicle, entry and occupant)."""
    n_v, k_all = ent.lane.shape
    front, rear = s + hl, s - hl
    occ = alive[:, None] & (front[:, None] > ent.start) & (rear[:, None] < ent.end)
    oi, ok = np.nonzero(occ)
    records = sorted((int(ent.lane[i, k]), int(i), int(k)) for i, k in zip(oi, ok, strict=True))
    gaps, leads, c_next, stop_j = (
        np.full(n_v, np.inf),
        np.zeros(n_v),
        -np.ones(n_v, int),
        np.full(n_v, np.inf),
    )
    for i in np.flatnonzero(alive):
        lo = int((ent.end[i] <= rear[i]).sum())
        for c in range(lo, min(lo + LOOKAHEAD, k_all)):
            for o, k in zip(oi, ok, strict=True):
                if ent.lane[o, k] == ent.lane[i, c] and o != i and ent.lane[i, c] >= 0:
                    p = ent.off[i, c] + (s[o] - ent.off[o, k])
                    if p > s[i] and p >= ent.start[i, c] - hl[o]:
                        gap = p - s[i] - hl[i] - hl[o]
                        if gap < gaps[i]:
                            gaps[i], leads[i] = gap, o
        nxt = np.flatnonzero(is_conn[i] & (ent.end[i] + RELEASE > rear[i]))
        if len(nxt):
            c_next[i], stop_j[i] = ent.lane[i, nxt[0]], ent.start[i, nxt[0]] - STOP_BACK
    return records, gaps, leads, c_next, stop_j


def test_event_occupancy_matches_a_scan_from_scratch():
    """Vehicles on random walks over a few shared lanes (one path with an overlapping lane-change
    window), random forward motion with stops; checked at every step."""
    rng = np.random.default_rng(3)
    lane_length = rng.uniform(8.0, 40.0, 8)
    rows = [chain_lanes(list(rng.integers(0, 8, 9)), lane_length) for _ in range(11)]
    rows.append([(2, 0.0, 0.0, 30.0), (5, 25.0, 20.0, 60.0), (6, 60.0, 60.0, 60.0 + lane_length[6])])
    ent = stack_entries(rows)
    is_conn = (ent.lane >= 0) & np.isin(ent.lane, [1, 4])
    n_v = len(rows)
    hl = rng.uniform(1.0, 3.0, n_v)
    s = rng.uniform(2.0, 20.0, n_v)
    alive = np.ones(n_v, bool)
    alive[3] = False  # never appears
    occ = LaneOccupancy(ent, is_conn, hl, LOOKAHEAD, RELEASE, STOP_BACK)
    for i in np.flatnonzero(alive):
        occ.advance(i, s[i] + hl[i], s[i] - hl[i])
    checked_leaders = 0
    for step in range(400):
        if step == 200:
            alive[7] = False
            occ.leave(7)
        for i in np.flatnonzero(alive & (s >= occ.next_s)):
            occ.advance(i, s[i] + hl[i], s[i] - hl[i])
        records, gaps, leads, c_next, stop_j = _brute(ent, is_conn, s, alive, hl)
        got = sorted((lane, i, k) for lane, recs in occ.records.items() for i, k, _, _ in recs)
        assert got == records, step
        g, vl = occ.leaders(s.tolist(), np.arange(n_v, dtype=float).tolist())  # "speed" = index
        assert np.array_equal(np.array(g), gaps), step
        assert np.array_equal(np.array(vl)[np.isfinite(gaps)], leads[np.isfinite(gaps)])
        assert np.array_equal(np.where(alive, occ.c_next, -1), c_next)
        assert np.array_equal(np.where(alive, occ.stop_j, np.inf), stop_j)
        checked_leaders += int(np.isfinite(gaps).sum())
        s = s + rng.uniform(0.0, 1.5, n_v) * (rng.random(n_v) < 0.8)
    assert checked_leaders > 300  # the walk really produced followers


def test_entries_out_of_driving_order_raise():
    ent = stack_entries([[(0, 0.0, 0.0, 10.0), (1, 10.0, 10.0, 5.0)]])
    with pytest.raises(ValueError, match="driving order"):
        LaneOccupancy(ent, np.zeros((1, 2), bool), np.ones(1), LOOKAHEAD, RELEASE, STOP_BACK)


def _junction():
    """Three vehicles each driving a 50 m road lane (0, 1, 2) into a 20 m connector (3, 4, 5);
    connectors 3 and 4 cross (shared zone ends 10 m along the other), 5 conflicts with none."""
    length = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0])
    ent = stack_entries([chain_lanes([a, a + 3], length) for a in range(3)])
    is_conn = ent.lane >= 3
    conflict = np.zeros((6, 6), bool)
    conflict[3, 4] = conflict[4, 3] = True
    clear = np.where(conflict, 10.0, 0.0)
    hl = np.full(3, 2.0)
    occ = LaneOccupancy(ent, is_conn, hl, LOOKAHEAD, RELEASE, STOP_BACK)
    return occ, Reservations(conflict, clear, 3), hl


def test_reservations_first_come_first_served():
    occ, res, hl = _junction()
    s = [40.0, 42.0, 41.0]
    for i in range(3):
        occ.advance(i, s[i] + hl[i], s[i] - hl[i])
    # all request at t = 0; the nearest to its stop line goes first: 1 (4 m) gets 4, then 2
    # gets 5, and 0 (conflicting with the earlier request of 1) waits
    assert res.serve(0, [0, 1, 2], [6.0, 4.0, 5.0], [False] * 3, occ, s) == [0]
    assert res.held == [-1, 4, 5] and res.free.tolist() == [True, False, False]
    # an earlier conflicting request blocks even when it is not granted itself
    _, fresh, _ = _junction()
    assert fresh.serve(0, [0, 1], [6.0, 4.0], [False, True], occ, s) == [1, 0]
    # 1 drives onto connector 4: its rear is 9 m along it (< 10 m, the shared zone), 0 waits
    s[1] = 50.0 + 9.0 + hl[1]
    occ.advance(1, s[1] + hl[1], s[1] - hl[1])
    assert res.serve(1, [0], [5.0], [False], occ, s) == [0]
    s[1] += 1.5  # rear 10.5 m along: out of the zone
    occ.advance(1, s[1] + hl[1], s[1] - hl[1])
    assert res.serve(2, [0], [5.0], [False], occ, s) == []
    assert res.held[0] == 3
    # a blocked way through (no room, a held crossing) keeps a request waiting
    res.release(0)
    assert res.held[0] == -1 and res.serve(3, [0], [5.0], [True], occ, s) == [0]


def test_reservations_priority_connector_ranks_first():
    """A request for a priority connector (one leaving the ego's route) ranks before earlier
    and nearer ones, but not before an overdue one."""
    occ, _, hl = _junction()
    s = [40.0, 42.0, 41.0]
    for i in range(3):
        occ.advance(i, s[i] + hl[i], s[i] - hl[i])
    _, plain, _ = _junction()
    prio = Reservations(plain._conflict, plain._clear, 3, priority=frozenset({3}))
    # without priority 1 (nearer) gets 4 and 0 waits (test above); with priority 3, 0 goes first
    assert prio.serve(0, [0, 1], [6.0, 4.0], [False, False], occ, s) == [1]
    assert prio.held[:2] == [3, -1]
    # 1 requested at t = 0, 0 only at t = 1: the priority request still ranks first
    _, late, _ = _junction()
    late = Reservations(late._conflict, late._clear, 3, priority=frozenset({3}))
    assert late.serve(0, [1], [4.0], [True], occ, s) == [1]
    assert late.serve(1, [0, 1], [6.0, 4.0], [False, False], occ, s) == [1]
    # an overdue request (front past the stop line by more than half the vehicle) ranks first
    _, over, _ = _junction()
    over = Reservations(over._conflict, over._clear, 3, priority=frozenset({3}))
    assert over.serve(0, [0, 1], [6.0, -2.5], [False, False], occ, s) == [0]
    assert over.held[:2] == [-1, 4]


def test_reservations_rank_by_request_time_then_overdue():
    occ, res, hl = _junction()
    s = [40.0, 40.0, 0.0]
    for i in range(2):
        occ.advance(i, s[i] + hl[i], s[i] - hl[i])
    # 0 requested first (t = 0, blocked ahead), so at t = 1 it ranks before 1 though farther
    assert res.serve(0, [0], [9.0], [True], occ, s) == [0]
    assert res.serve(1, [0, 1], [8.0, 2.0], [False, False], occ, s) == [1]
    assert res.held[:2] == [3, -1]
    # a request made with the front past the stop line by more than half the vehicle ranks first
    occ2, res2, _ = _junction()
    for i in range(2):
        occ2.advance(i, s[i] + hl[i], s[i] - hl[i])
    assert res2.serve(5, [0, 1], [1.0, -2.5], [False, False], occ2, s) == [0]
    assert res2.held[:2] == [-1, 4]


def _walk_reference(length, speed, spawn, enabled, crossing, gate, gate_end, steps, dt, busy):
    """The pedestrian rule stepped for everyone: (T, P) arc lengths and the held crossings."""
    n_c = 100
    pc = np.where(crossing >= 0, crossing, n_c)
    ped_s, out, held = np.zeros(len(speed)), [], []
    for t in range(steps):
        active = enabled & (t >= spawn)
        out.append(ped_s.copy())
        if t == steps - 1:
            break
        step = speed * dt
        is_busy = np.array([c < n_c and busy(t, c) for c in pc])
        waiting = (pc < n_c) & (ped_s <= gate) & (ped_s + step > gate) & is_busy
        ped_s = np.where(active & ~waiting, np.minimum(ped_s + step, length), ped_s)
        near = active & (pc < n_c) & (ped_s >= gate - 1.0) & (ped_s <= gate_end)
        held.append(set(pc[near].tolist()))
    return np.array(out), held


def test_walkers_match_the_stepped_rule():
    length = np.array([3.0, 30.0, 20.0, 20.0, 20.0])
    speed = np.array([1.3, 1.1, 1.0, 1.45, 1.2])
    spawn = np.array([0, 40, 0, 12, 0])
    enabled = np.array([True, True, True, True, False])
    crossing = np.array([-1, -1, 0, 1, 2])
    gate, gate_end = np.array([0.0, 0.0, 2.0, 4.0, 2.0]), np.array([0.0, 0.0, 9.0, 12.0, 9.0])
    steps, dt = 201, 0.1

    def busy(t: int, c: int) -> bool:  # crossing 0 has traffic from 1 s to 6 s, crossing 1 never
        return c == 0 and 10 <= t < 60

    ref, ref_held = _walk_reference(length, speed, spawn, enabled, crossing, gate, gate_end, steps, dt, busy)
    w = Walkers(length, speed, spawn, enabled, crossing, gate, gate_end, steps=steps, dt=dt)
    held = [w.step(t, lambda c, t=t: busy(t, c)) for t in range(steps - 1)]
    assert np.array_equal(w.ped_s, ref) and held == ref_held
    assert np.array_equal(w.valid, enabled & (np.arange(steps)[:, None] >= spawn))
    # hand-worked: walker 2 reaches its gate (2 m) after ~2 s, waits until t = 6 s, then walks on
    # (19 steps of 0.1 m before, 140 after)
    stuck = np.flatnonzero(np.diff(w.ped_s[:, 2]) == 0)
    assert 19 <= stuck[0] <= 21 and stuck[-1] == 59 and w.ped_s[-1, 2] == pytest.approx(1.9 + 14.0)
    assert w.ped_s[-1, 0] == 3.0 and w.ped_s[40, 1] == 0.0 and (w.ped_s[:, 4] == 0).all()
