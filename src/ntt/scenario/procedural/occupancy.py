"""Which vehicle occupies which lane, kept up to date by events, and the leader search.

A vehicle i with box [rear, front] (path arc length, m) occupies entry k of its
:class:`~ntt.scenario.procedural.paths.LaneEntries` while ``start[k] < front`` and ``rear < end[k]``.
Entries are in driving order (starts and ends non-decreasing) and a vehicle only moves forward,
so the occupied entries are a window ``[lo, hi)`` whose bounds only grow: each vehicle keeps
the two pointers (and one into its connector entries, its next junction), and the simulation
calls :meth:`LaneOccupancy.advance` only when its arc length reaches ``next_s``, a little
before its box can pass the next entry start, entry end or connector release point (one
vectorized test). Between such events nothing here changes.

Records are ``(vehicle, entry, entry offset, half length)``: the vehicle's centre sits at lane
arc length ``s - offset``. They are kept per lane, sorted by (vehicle, entry). A vehicle's
leader is searched among the records on the ``lookahead`` entries from its ``lo``; that list of
candidates is rebuilt only when the window moves or a record on one of its lanes comes or goes.
"""

from __future__ import annotations

from bisect import insort

import numpy as np

from ntt.scenario.procedural.paths import LaneEntries

INF = float("inf")
EVENT_SLACK = 1e-6  # advance() is called this much early (m), so rounding cannot delay an event


class LaneOccupancy:
    """Lane occupancy of V vehicles (see the module docstring).

    ent          lane entries (V, K); is_conn (V, K) bool, entry k is a junction connector
    half_length  (V,) m; lookahead: entries searched for a leader from the first one the rear
    has not left; release_margin (m): the next connector stays "next" until the rear is this
    far past its end; stop_back (m): its stop line lies this far before its start.
    """

    def __init__(
        self,
        ent: LaneEntries,
        is_conn: np.ndarray,
        half_length: np.ndarray,
        lookahead: int,
        release_margin: float,
        stop_back: float,
    ):
        n_v = ent.lane.shape[0]
        real = ent.lane >= 0
        self.lanes = [ent.lane[i, real[i]].tolist() for i in range(n_v)]
        self.offs = [ent.off[i, real[i]].tolist() for i in range(n_v)]
        self.starts = [ent.start[i, real[i]].tolist() for i in range(n_v)]
        self.ends = [ent.end[i, real[i]].tolist() for i in range(n_v)]
        for i in range(n_v):
            if np.any(np.diff(self.starts[i]) < 0) or np.any(np.diff(self.ends[i]) < 0):
                raise ValueError(f"lane entries of path {i} are not in driving order")
        self.conn = [np.flatnonzero(is_conn[i, real[i]]).tolist() for i in range(n_v)]
        self.hl = half_length.tolist()
        self.lookahead, self.release_margin, self.stop_back = lookahead, release_margin, stop_back
        self.lo, self.hi, self.cn = [0] * n_v, [0] * n_v, [0] * n_v
        self.next_s = np.full(n_v, INF)  # call advance() once s reaches this (m)
        self.stop_j = np.full(n_v, INF)  # stop line before the next connector (path arc length)
        self.c_next = [-1] * n_v  # next connector lane, -1 if none
        self.conn_entry = [-1] * n_v  # its entry index
        self.records: dict[int, list[tuple[int, int, float, float]]] = {}
        self._window: list[list[tuple[int, float, float]]] = [[] for _ in range(n_v)]  # lane, off, start
        self._watchers: dict[int, set[int]] = {}  # lane -> vehicles with it in their window
        self._cand: list[list[tuple[float, float, int, float, float]]] = [[] for _ in range(n_v)]
        self._searching: set[int] = set()  # vehicles with candidates
        self._dirty: set[int] = set()  # vehicles whose candidates are stale

    def _add(self, lane: int, record: tuple[int, int, float, float]) -> None:
        insort(self.records.setdefault(lane, []), record)
        self._dirty |= self._watchers.get(lane, set())

    def _remove(self, lane: int, record: tuple[int, int, float, float]) -> None:
        self.records[lane].remove(record)
        self._dirty |= self._watchers.get(lane, set())

    def _set_window(self, i: int, window: list[tuple[int, float, float]]) -> None:
        for lane, _, _ in self._window[i]:
            self._watchers[lane].discard(i)
        for lane, _, _ in window:
            self._watchers.setdefault(lane, set()).add(i)
        self._window[i] = window
        self._dirty.add(i)

    def advance(self, i: int, front: float, rear: float) -> bool:
        """Move vehicle i's pointers to its box [rear, front]; True if its next connector changed."""
        lanes, offs, starts, ends, h = self.lanes[i], self.offs[i], self.starts[i], self.ends[i], self.hl[i]
        n, lo, hi = len(lanes), self.lo[i], self.hi[i]
        while hi < n and starts[hi] < front:  # the front enters entry hi
            self._add(lanes[hi], (i, hi, offs[hi], h))
            hi += 1
        moved = lo < n and ends[lo] <= rear
        while lo < n and ends[lo] <= rear:  # the rear leaves entry lo
            self._remove(lanes[lo], (i, lo, offs[lo], h))
            lo += 1
        self.lo[i], self.hi[i] = lo, hi
        if moved or not self._window[i]:
            self._set_window(
                i, [(lanes[k], offs[k], starts[k]) for k in range(lo, min(lo + self.lookahead, n))]
            )
        nxt = min(ends[lo] + h if lo < n else INF, starts[hi] - h if hi < n else INF)
        conn, c = self.conn[i], self.cn[i]
        changed = False
        while c < len(conn) and ends[conn[c]] + self.release_margin <= rear:
            c += 1
            changed = True
        self.cn[i] = c
        if c < len(conn):
            k = conn[c]
            self.c_next[i], self.conn_entry[i] = lanes[k], k
            self.stop_j[i] = starts[k] - self.stop_back
            nxt = min(nxt, ends[k] + self.release_margin + h)
        else:
            self.c_next[i], self.conn_entry[i] = -1, -1
            self.stop_j[i] = INF
        self.next_s[i] = nxt - EVENT_SLACK
        return changed

    def leave(self, i: int) -> None:
        """Vehicle i disappears (its path ended)."""
        for k in range(self.lo[i], self.hi[i]):
            self._remove(self.lanes[i][k], (i, k, self.offs[i][k], self.hl[i]))
        self.lo[i] = self.hi[i]
        self._set_window(i, [])
        self.next_s[i] = self.stop_j[i] = INF
        self.c_next[i] = -1

    def on_lane(self, lane: int) -> list[tuple[int, int, float, float]]:
        """Records (vehicle, entry, offset, half length) of the vehicles on ``lane``."""
        return self.records.get(lane, [])

    def _refresh(self) -> None:
        get = self.records.get
        for i in self._dirty:
            cand = [
                (w_off, w_start, o, off, ho)
                for lane, w_off, w_start in self._window[i]
                for o, _, off, ho in get(lane, ())
                if o != i
            ]
            self._cand[i] = cand
            if cand:
                self._searching.add(i)
            else:
                self._searching.discard(i)
        self._dirty = set()

    def leaders(self, s: list[float], v: list[float]) -> tuple[list[float], list[float]]:
        """Per vehicle (V lists): bumper gap (m) to, and speed (m/s) of, the nearest vehicle ahead
        on the lanes of its window (inf, 0 if none). A vehicle at lane arc length q on entry
        (off_w, start_w) of i's path is ahead at path arc length p = off_w + q if p > s_i and
        p >= start_w - its half length; ties go to the first in window, then record order."""
        if self._dirty:
            self._refresh()
        gaps, v_lead = [INF] * len(s), [0.0] * len(s)
        hl, cands = self.hl, self._cand
        for i in self._searching:
            best, si, hi = INF, s[i], hl[i]
            for w_off, w_start, o, off, ho in cands[i]:
                p = w_off + (s[o] - off)
                if p > si and p >= w_start - ho:
                    gap = p - si - hi - ho
                    if gap < best:
                        best, gaps[i], v_lead[i] = gap, gap, v[o]
        return gaps, v_lead
