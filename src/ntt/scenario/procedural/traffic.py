"""The other vehicles: moving vehicles on lane sequences and parked cars on parking strips
(global frame, meters, m/s).

Moving vehicles, in this order (each kept only where it starts clear of the others on its lane):
- with probability ``lead_prob`` a *lead vehicle* ahead of the ego in its lane (bumper gap
  uniform in [``lead_gap_min``, ``lead_gap_max``], widened to the ego's safe gap and moved past
  a junction in the way); it follows the ego's route up to the route's first lane change;
- a share ``near_ego_frac`` on road lanes near the ego's drive (:mod:`.near_ego`): the ego's
  lanes, their neighbours, the oncoming lanes and the arms of the junctions it passes;
- the rest town-wide (lane weight ``exp(-distance to the ego start / spawn_scale)``).
The last two drive random lane walks. A vehicle's desired speed is a factor
(``vehicle_speed_factor_*``; the lead vehicle's: a share of the ego's) times the speed limit of
the lane it is on; it starts at a share of its desired speed there. On the ego's own lanes a
vehicle starts only at the safe gap (:func:`~ntt.scenario.procedural.near_ego.safe_gap`) ahead
of or behind the ego. Parked cars take a share ``parked_near_frac`` of the parking slots near
the drive, the rest town-wide.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.geometry import arc_length
from ntt.scenario.procedural.expert import EgoPlan
from ntt.scenario.procedural.near_ego import Drive, near_weights, safe_gap, start_xy
from ntt.scenario.procedural.paths import chain_lanes
from ntt.scenario.procedural.style import TownStyle, TrafficConfig
from ntt.scenario.procedural.town import Town
from ntt.vocabulary import EGO_LENGTH, STRAIGHT

STRAIGHT_WEIGHT = 2.0  # random lane walks: a straight connector is twice as likely as a turn
MIN_SPAWN_LANE = 20.0  # vehicles start on road lanes at least this long (m) ...
SPAWN_START, SPAWN_END = 2.0, 8.0  # ... this far from the lane start, and from its crossing (m)
EGO_HALF_LENGTH = EGO_LENGTH / 2
LEAD_TRIES = 8  # positions tried for the lead vehicle
LEAD_SPEED_MIN = 0.8  # a lead vehicle's initial speed and speed factor: this share of the ego's or more


@dataclass
class Vehicles:
    """Moving vehicles: paths as lane sequences, initial state, speed factor (desired speed /
    speed limit), box sizes."""

    polylines: list[np.ndarray]
    entries: list[list[tuple[int, float, float, float]]]
    s0: np.ndarray
    v0: np.ndarray
    speed_factor: np.ndarray
    length: np.ndarray
    width: np.ndarray


@dataclass
class Parked:
    pose: np.ndarray  # (P, 3) x, y, yaw
    length: np.ndarray
    width: np.ndarray


def vehicle_sizes(rng: np.random.Generator, cfg: TrafficConfig, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(length, width) of n vehicles: trucks ~7.5-8.5 x 2.45, vans ~5.2 x 2.05, cars ~4.5 x 1.88 (m)."""
    r = rng.random(n)
    truck, van = r < cfg.truck_prob, (r >= cfg.truck_prob) & (r < cfg.truck_prob + cfg.van_prob)
    length = np.where(
        truck, rng.uniform(7.5, 8.5, n), np.where(van, rng.uniform(5.0, 5.5, n), rng.uniform(4.2, 4.9, n))
    )
    width = np.where(
        truck, rng.uniform(2.4, 2.5, n), np.where(van, rng.uniform(2.0, 2.1, n), rng.uniform(1.8, 1.95, n))
    )
    return length, width


def _lane_walk(rng: np.random.Generator, town: Town, lanes: list[int], need: float) -> list[int]:
    """``lanes`` extended by random successors until the sequence is ``need`` m long."""
    lanes, total = list(lanes), float(town.lane_length[lanes].sum())
    while total < need:
        succ = town.map.lane_successors[lanes[-1]]
        w = np.array([STRAIGHT_WEIGHT if town.lane_turn[j] == STRAIGHT else 1.0 for j in succ])
        lanes.append(int(succ[rng.choice(len(succ), p=w / w.sum())]) if len(succ) > 1 else succ[0])
        total += float(town.lane_length[lanes[-1]])
    return lanes


def _spawn_range(town: Town, style: TownStyle, lane: int) -> tuple[float, float]:
    """Lane arc lengths (m) where a vehicle centre may start on ``lane``."""
    return SPAWN_START, float(town.lane_length[lane]) - style.crossing_width - SPAWN_END


def _start_speed(town: Town, style: TownStyle, cfg: TrafficConfig, lane: int, q: float, v: float) -> float:
    """``v`` (m/s), or less where a vehicle at arc length q of ``lane`` must brake comfortably
    to stop before the end of the lane's spawn range (its crossing)."""
    return min(v, float(np.sqrt(2 * cfg.comfort_decel * max(_spawn_range(town, style, lane)[1] - q, 0.0))))


def _near_slots(
    town: Town, style: TownStyle, road: np.ndarray, drive: Drive
) -> tuple[np.ndarray, np.ndarray]:
    """(lane, lane arc length) of the vertices of the lanes ``road`` near the drive where a
    vehicle may start."""
    polys = [town.map.lanes[i] for i in road]
    lane = np.concatenate([np.full(len(p), i) for i, p in zip(road, polys, strict=True)])
    q = np.concatenate([arc_length(p) for p in polys])
    hi = town.lane_length[lane] - style.crossing_width - SPAWN_END
    ok = (q >= SPAWN_START) & (q <= hi) & drive.near(np.concatenate(polys))
    return lane[ok], q[ok]


def _lead(town: Town, style: TownStyle, ego: EgoPlan, p_min: float) -> tuple[int, float] | None:
    """(route index, lane arc length) of the first start position at path arc length >= p_min on
    a road lane of the ego's route, within the lane's spawn range and where the ego's path runs
    on that lane alone (not during a lane change)."""
    ent = ego.entries
    for k, (lane, off, start, end) in enumerate(ent):
        if town.map.lane_is_connector[lane] or town.lane_length[lane] < MIN_SPAWN_LANE:
            continue
        lo, hi = _spawn_range(town, style, lane)
        alone_from = max(start, ent[k - 1][3]) if k > 0 else start
        alone_to = min(end, ent[k + 1][2]) if k + 1 < len(ent) else end
        q = max(p_min - off, lo, alone_from - off)
        if q <= min(hi, alone_to - off):
            return k, q
    return None


def spawn_vehicles(
    rng: np.random.Generator, town: Town, style: TownStyle, cfg: TrafficConfig, ego: EgoPlan, drive: Drive
) -> Vehicles:
    """Up to ``num_vehicles`` moving vehicles (see the module docstring), none starting blocked."""
    n_all = cfg.num_vehicles
    road = np.flatnonzero(~town.map.lane_is_connector & (town.lane_length >= MIN_SPAWN_LANE))
    mids = np.array([town.map.lanes[i][len(town.map.lanes[i]) // 2] for i in road])
    ego_xy = start_xy(ego)
    far = rng.choice(road, size=3 * n_all, p=near_weights(mids, ego_xy, cfg.spawn_scale))
    near_lane, near_q = _near_slots(town, style, road, drive)
    n_near = int(round(cfg.near_ego_frac * n_all)) if len(near_lane) else 0
    near = rng.integers(0, len(near_lane), 3 * n_near) if n_near else np.zeros(0, np.int64)
    n_cand = 1 + len(near) + len(far)  # candidate 0 is the lead vehicle
    lengths, widths = vehicle_sizes(rng, cfg, n_cand)
    factor = rng.uniform(cfg.vehicle_speed_factor_min, cfg.vehicle_speed_factor_max, n_cand)
    start_share = rng.uniform(0.5, 1.0, n_cand)  # of the desired speed on the start lane
    ego_off: dict[int, float] = {}
    for lane, off, _, _ in ego.entries:
        ego_off.setdefault(lane, off)
    placed: dict[int, list[tuple[float, float]]] = {}
    out = Vehicles([], [], [], [], [], [], [])
    need = cfg.vehicle_speed_factor_max * float(town.speed_limit.max()) * cfg.duration_s + 30.0

    def place(lanes: list[int], q: float, i: int, v_start: float) -> bool:
        """Start vehicle i (size index) at arc length q of lanes[0] at speed v_start (see
        _start_speed), unless it is not clear of the ego and the vehicles on its lane."""
        lane, hl = lanes[0], lengths[i] / 2
        v0 = _start_speed(town, style, cfg, lane, q, v_start)
        if lane in ego_off:
            p = ego_off[lane] + q
            if abs(p - ego.s0) - EGO_HALF_LENGTH - hl < safe_gap(p > ego.s0, ego.v0, v0, cfg):
                return False
        if any(abs(q - q2) < 6.0 + lengths[i] + 1.2 * max(v0, v2) for q2, v2 in placed.get(lane, [])):
            return False
        placed.setdefault(lane, []).append((q, v0))
        seq = _lane_walk(rng, town, lanes, q + need)
        out.polylines.append(np.concatenate([town.map.lanes[j] for j in seq]))
        out.entries.append(chain_lanes(seq, town.lane_length))
        for name, value in (
            ("s0", q),
            ("v0", v0),
            ("speed_factor", factor[i]),
            ("length", lengths[i]),
            ("width", widths[i]),
        ):
            getattr(out, name).append(value)
        return True

    def start_v(i: int, lane: int) -> float:
        return float(start_share[i] * factor[i] * town.speed_limit[lane])

    if n_all and rng.random() < cfg.lead_prob:
        lead_v0 = ego.v0 * rng.uniform(LEAD_SPEED_MIN, 1.0)  # it goes with the flow ...
        factor[0] = ego.speed_factor * rng.uniform(LEAD_SPEED_MIN, 1.0)  # ... and the ego catches up
        gap, reach = rng.uniform(cfg.lead_gap_min, cfg.lead_gap_max), EGO_HALF_LENGTH + lengths[0] / 2
        for _ in range(LEAD_TRIES):  # move on until the gap is safe at the speed it can start with
            at = _lead(town, style, ego, ego.s0 + reach + gap)
            if at is None:
                break
            k, q = at
            gap = max(
                gap, safe_gap(True, ego.v0, _start_speed(town, style, cfg, ego.lanes[k], q, lead_v0), cfg)
            )
            if ego.entries[k][1] + q - ego.s0 - reach >= gap:
                lanes = [ego.lanes[k]]
                for nxt in ego.lanes[k + 1 :]:  # the route, up to its first lane change
                    if nxt not in town.map.lane_successors[lanes[-1]]:
                        break
                    lanes.append(nxt)
                place(lanes, q, 0, lead_v0)
                break
    jitter = rng.uniform(-0.5, 0.5, len(near)) * 2.5
    for j, slot in enumerate(near.tolist()):
        if len(out.s0) >= n_near:
            break
        lane = int(near_lane[slot])
        lo, hi = _spawn_range(town, style, lane)
        place([lane], float(np.clip(near_q[slot] + jitter[j], lo, hi)), 1 + j, start_v(1 + j, lane))
    far_q = rng.random(len(far))
    for j, lane in enumerate(far.tolist()):
        if len(out.s0) >= n_all:
            break
        lo, hi = _spawn_range(town, style, lane)
        i = 1 + len(near) + j
        place([lane], lo + far_q[j] * max(hi - lo, 0.5), i, start_v(i, lane))
    for name in ("s0", "v0", "speed_factor", "length", "width"):
        setattr(out, name, np.asarray(getattr(out, name), dtype=np.float64))
    return out


def place_parked(
    rng: np.random.Generator, town: Town, cfg: TrafficConfig, ego: EgoPlan, drive: Drive
) -> Parked:
    """Cars and vans on free parking slots (see the module docstring)."""
    slots = town.roads.parking
    if not slots or cfg.num_parked == 0:
        return Parked(np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    slots = np.concatenate(slots)
    n = min(cfg.num_parked, len(slots))
    near = np.flatnonzero(drive.near(slots[:, :2]))
    n_near = min(int(round(cfg.parked_near_frac * n)), len(near))
    pick = rng.choice(near, size=n_near, replace=False)
    w = near_weights(slots[:, :2], start_xy(ego), cfg.spawn_scale)
    w[pick] = 0.0
    rest = rng.choice(len(slots), size=n - n_near, replace=False, p=w / w.sum()) if n > n_near else pick[:0]
    pose = slots[np.concatenate([pick, rest])].copy()
    pose[:, 2] += rng.uniform(-0.03, 0.03, n)
    no_trucks = TrafficConfig(truck_prob=0.0, van_prob=cfg.van_prob)
    length, width = vehicle_sizes(rng, no_trucks, n)
    return Parked(pose, length, width)
