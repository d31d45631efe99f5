"""Pedestrians and the crossings they share with vehicles (path arc lengths in m, m/s).

A pedestrian walks its path at constant speed from its spawn step. One that crosses a road
waits before the curb (its *gate*) while a vehicle is committed to the crossing, i.e. on it or
within its stopping distance, and holds the crossing from 1 m before the gate to its far end
(``gate_end``). Pedestrians that cross nothing never interact, so their whole track is computed
at once; only the crossers are stepped.

A vehicle's *passage* over crossing c is the interval [a, b] of its path on the crossing.
Vehicles stop before a held crossing while they still can.
"""

from __future__ import annotations

import numpy as np

from ntt.scenario.procedural.paths import LaneEntries
from ntt.scenario.procedural.town import Town

GATE_HOLD_BEFORE = 1.0  # a pedestrian holds its crossing from this far before its gate (m)
COMMIT_MIN_SPEED = 0.3  # a vehicle slower than this (m/s) is committed only to a crossing it is on
STOP_BEFORE_CROSSING = 1.0  # vehicles stop this far before a held crossing (m)
INF = float("inf")


class Passages:
    """The vehicles' passages over crossings (lanes inside each entry's window only), and what
    they mean for pedestrians and vehicles. Vehicle arrays (V,): half length (m), braking limit
    (m/s^2); comfort_decel (m/s^2) sets the comfortable stopping distance, dt (s) the step."""

    def __init__(
        self,
        town: Town,
        ent: LaneEntries,
        half_length: np.ndarray,
        max_decel: np.ndarray,
        comfort_decel: float,
        dt: float,
    ):
        lane = np.maximum(ent.lane, 0)
        cid = np.where((ent.lane >= 0)[..., None], town.passage_crossing[lane], town.num_crossings)
        a = ent.off[..., None] + town.passage_s0[lane]
        b = ent.off[..., None] + town.passage_s1[lane]
        cid = np.where((b < ent.start[..., None]) | (a > ent.end[..., None]), town.num_crossings, cid)
        self.of: dict[int, list[tuple[int, float, float]]] = {}  # crossing -> (vehicle, a, b)
        for i, k, p in zip(*np.nonzero(cid < town.num_crossings), strict=True):
            self.of.setdefault(int(cid[i, k, p]), []).append((int(i), float(a[i, k, p]), float(b[i, k, p])))
        self._hl, self._md2 = half_length.tolist(), (2 * max_decel).tolist()
        self._b2, self._dt = 2 * comfort_decel, dt

    def committed(self, c: int, alive: np.ndarray, s: list[float], v: list[float]) -> bool:
        """Is a vehicle committed to crossing c: on it, or (moving) within its comfortable
        stopping distance (plus two steps of travel and 0.5 m) of it?"""
        for i, a, e in self.of.get(c, ()):
            if alive[i]:
                vi, hi = v[i], self._hl[i]
                d = a - (s[i] + hi)
                if (d < 0 and e > s[i] - hi) or (
                    0 <= d < vi * vi / self._b2 + 2 * vi * self._dt + 0.5 and vi > COMMIT_MIN_SPEED
                ):
                    return True
        return False

    def stops(self, held: set[int], alive: np.ndarray, s: list[float], v: list[float]) -> dict[int, float]:
        """Vehicle -> stop line (path arc length, m) before the nearest crossing in ``held``
        (held by a pedestrian) that the vehicle can still stop for with its braking limit."""
        out: dict[int, float] = {}
        for c in held:
            for i, a, _ in self.of.get(c, ()):
                vi = v[i]
                if alive[i] and a - (s[i] + self._hl[i]) > vi * vi / self._md2[i]:
                    out[i] = min(out.get(i, INF), a - STOP_BEFORE_CROSSING)
        return out


class Walkers:
    """P pedestrians over ``steps`` steps: ``ped_s`` (T, P) arc length, ``valid`` (T, P).

    Inputs are SimInput's ``ped_*`` arrays (P,): path length (m), speed (m/s), spawn step,
    enabled, crossing id (-1: none) and the gate interval [gate, gate_end] on the path (m)."""

    def __init__(
        self,
        path_length: np.ndarray,
        speed: np.ndarray,
        spawn: np.ndarray,
        enabled: np.ndarray,
        crossing: np.ndarray,
        gate: np.ndarray,
        gate_end: np.ndarray,
        steps: int,
        dt: float,
    ):
        n_p = len(speed)
        t = np.arange(steps)[:, None]
        self.valid = enabled & (t >= spawn)
        self.step_len = speed * dt
        # the free walk: after n moves, the sequential sum of n steps, capped at the path end
        moves_of = np.concatenate([np.zeros((1, n_p)), np.broadcast_to(self.step_len, (steps, n_p))])
        walked = np.cumsum(moves_of, axis=0)
        moves = np.where(enabled, np.clip(t - spawn, 0, None), 0)
        self.ped_s = np.minimum(walked[moves, np.arange(n_p)], path_length)
        self.crossers = np.flatnonzero(crossing >= 0).tolist()
        self._at = [0.0] * n_p
        self._len, self._step = path_length.tolist(), self.step_len.tolist()
        self._spawn, self._enabled = spawn.tolist(), enabled.tolist()
        self._crossing, self._gate, self._gate_end = crossing.tolist(), gate.tolist(), gate_end.tolist()

    def step(self, t: int, busy) -> set[int]:
        """Move the crossers from step t to t + 1 (the state at t is already in ``ped_s[t]``);
        ``busy(c)`` says whether a vehicle is committed to crossing c. Returns the crossings
        held by a pedestrian after the move."""
        held: set[int] = set()
        pos, row = self._at, self.ped_s[t + 1]
        for p in self.crossers:
            if not self._enabled[p] or t < self._spawn[p]:
                continue
            at, step, gate, c = pos[p], self._step[p], self._gate[p], self._crossing[p]
            if not (at <= gate and at + step > gate and busy(c)):
                at = min(at + step, self._len[p])
                pos[p] = at
            row[p] = at
            if gate - GATE_HOLD_BEFORE <= at <= self._gate_end[p]:
                held.add(c)
        return held
