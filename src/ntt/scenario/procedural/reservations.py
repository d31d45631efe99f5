"""Junction reservations: a vehicle near the stop line of its next connector requests it;
requests are served first come first served (earlier request step, then nearer to the stop
line, then lower vehicle index; a request for a ``priority`` connector, one leaving the ego's
route where its approach has the green light, counts as the earliest) and granted unless

- a conflicting connector was requested earlier in the same round (granted or not),
- a conflicting connector is held by a vehicle whose rear has not yet left the zone the two
  share (``Town.clear``, m along the holder's connector), or
- the caller says the way through is blocked (no room behind the connector, a held crossing).

A reservation is kept until the holder's next connector changes (:meth:`release`).
"""

from __future__ import annotations

import numpy as np

from ntt.scenario.procedural.occupancy import INF, LaneOccupancy

PRIORITY_TIME = -1e18  # the request time for a priority connector: before any step, after -inf


class Reservations:
    """``held[i]``: the connector lane vehicle i holds (-1: none); ``free`` (V,) bool: holds none.

    conflict (L, L) bool and clear (L, L) m are the town's connector conflict tables; priority:
    the connector lanes whose requests rank first (after overdue ones)."""

    def __init__(
        self, conflict: np.ndarray, clear: np.ndarray, n_vehicles: int, priority: frozenset[int] = frozenset()
    ):
        self._conflict, self._clear, self._priority = conflict, clear, priority
        self.held = [-1] * n_vehicles
        self.free = np.ones(n_vehicles, bool)
        self._holders: dict[int, set[int]] = {}  # held connector lane -> its holders
        self._req_time: dict[int, float] = {}  # of the vehicles requesting in the last round
        self._conflicts: dict[int, set[int]] = {}
        self._zone: dict[tuple[int, int], float] = {}

    def release(self, i: int) -> None:
        lane = self.held[i]
        if lane >= 0:
            self.held[i], self.free[i] = -1, True
            self._holders[lane].discard(i)
            if not self._holders[lane]:
                del self._holders[lane]

    def _conflicts_of(self, lane: int) -> set[int]:
        if lane not in self._conflicts:
            self._conflicts[lane] = set(np.flatnonzero(self._conflict[lane]).tolist())
        return self._conflicts[lane]

    def _zone_end(self, holder_lane: int, lane: int) -> float:
        key = (holder_lane, lane)
        if key not in self._zone:
            self._zone[key] = float(self._clear[holder_lane, lane])
        return self._zone[key]

    def serve(
        self,
        t: int,
        want: list[int],
        d_stop: list[float],
        blocked_ahead: list[bool],
        lanes: LaneOccupancy,
        s: list[float],
    ) -> list[int]:
        """One round at step t: ``want`` the requesting vehicles (ascending), ``d_stop`` their
        distance front -> stop line (m), ``blocked_ahead`` whether their way through is blocked,
        ``s`` every vehicle's arc length (m). Grants what it can and returns the vehicles left
        waiting. A request made with the front past the stop line by more than half the vehicle
        ranks first, then one for a priority connector."""
        hl, offs, conn_entry, c_next = lanes.hl, lanes.offs, lanes.conn_entry, lanes.c_next
        last, req_time = self._req_time, {}
        for i, d in zip(want, d_stop, strict=True):
            now = -INF if d < -hl[i] else PRIORITY_TIME if c_next[i] in self._priority else float(t)
            req_time[i] = min(last.get(i, INF), now)
        self._req_time = req_time
        order = [a for _, _, a in sorted(zip(req_time.values(), d_stop, range(len(want)), strict=True))]
        holders, conflicts = self._holders, self._conflicts
        earlier: set[int] = set()
        waiting = []
        for a in order:
            i = want[a]
            c = c_next[i]
            conf = conflicts.get(c)
            if conf is None:
                conf = self._conflicts_of(c)
            blocked = blocked_ahead[a] or not conf.isdisjoint(earlier)
            earlier.add(c)
            if not blocked and not conf.isdisjoint(holders):
                for h_lane in conf.intersection(holders):
                    zone = self._zone_end(h_lane, c)
                    # rear of each holder, lane arc length on the held connector
                    if any(s[h] - hl[h] - offs[h][conn_entry[h]] < zone for h in holders[h_lane]):
                        blocked = True
                        break
            if blocked:
                waiting.append(i)
            else:
                self.held[i], self.free[i] = c, False
                holders.setdefault(c, set()).add(i)
        return waiting
