"""The other road users: moving vehicles on random lane sequences, parked cars on parking
strips and pedestrians on sidewalks and crossings (global frame, meters, m/s).

Everything is placed near the ego's start (weight ``exp(-distance / spawn_scale)``), never in
the ego's way at the start (nothing on the ego's route lanes from 25 m behind to 50 m ahead).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.data.procedural.expert import EgoPlan
from ntt.data.procedural.paths import chain_lanes
from ntt.data.procedural.style import TownStyle, TrafficConfig
from ntt.data.procedural.town import Town

EGO_CLEAR_BEHIND, EGO_CLEAR_AHEAD = 25.0, 50.0  # no vehicle spawns here on the ego's lanes (m)
STRAIGHT_WEIGHT = 2.0  # random lane walks: a straight connector is twice as likely as a turn
PED_SIZE = (0.5, 0.7)  # pedestrian box side (m), uniform
GATE_CLEARANCE = 0.7  # a pedestrian waits this far before the curb (m)


@dataclass
class Vehicles:
    """Moving vehicles: paths as lane sequences, initial state, IDM parameters, box sizes."""

    polylines: list[np.ndarray]
    entries: list[list[tuple[int, float, float, float]]]
    s0: np.ndarray
    v0: np.ndarray
    v_des: np.ndarray
    length: np.ndarray
    width: np.ndarray


@dataclass
class Parked:
    pose: np.ndarray  # (P, 3) x, y, yaw
    length: np.ndarray
    width: np.ndarray


@dataclass
class Pedestrians:
    """Walkers on fixed paths; ``crossing`` (-1: none) is crossed on [gate, gate_end] of the path."""

    polylines: list[np.ndarray]
    speed: np.ndarray
    spawn: np.ndarray  # first valid step
    crossing: np.ndarray
    gate: np.ndarray
    gate_end: np.ndarray
    size: np.ndarray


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


def _near_weights(points: np.ndarray, origin: np.ndarray, scale: float) -> np.ndarray:
    w = np.exp(-np.linalg.norm(points - origin, axis=1) / scale)
    return w / w.sum()


def _lane_walk(rng: np.random.Generator, town: Town, lane: int, need: float) -> list[int]:
    lanes, total = [lane], float(town.lane_length[lane])
    while total < need:
        succ = town.map.lane_successors[lanes[-1]]
        w = np.array([STRAIGHT_WEIGHT if town.lane_turn[j] == 0 else 1.0 for j in succ])
        lanes.append(int(succ[rng.choice(len(succ), p=w / w.sum())]) if len(succ) > 1 else succ[0])
        total += float(town.lane_length[lanes[-1]])
    return lanes


def spawn_vehicles(
    rng: np.random.Generator, town: Town, style: TownStyle, cfg: TrafficConfig, ego: EgoPlan
) -> Vehicles:
    """Up to ``num_vehicles`` vehicles on road lanes, spaced so that none starts blocked."""
    lanes_xy = town.map.lanes
    road = np.flatnonzero(~town.map.lane_is_connector & (town.lane_length >= 20.0))
    mids = np.array([lanes_xy[i][len(lanes_xy[i]) // 2] for i in road])
    ego_xy = interp_xy(ego.polyline, ego.s0)
    picks = rng.choice(road, size=3 * cfg.num_vehicles, p=_near_weights(mids, ego_xy, cfg.spawn_scale))
    ego_off = {}
    for lane, off, _, _ in ego.entries:
        ego_off.setdefault(lane, off)
    placed: dict[int, list[tuple[float, float]]] = {}
    out = Vehicles([], [], [], [], [], [], [])
    lengths, widths = vehicle_sizes(rng, cfg, len(picks))
    for i, lane in enumerate(picks):
        if len(out.s0) >= cfg.num_vehicles:
            break
        lane = int(lane)
        length = float(town.lane_length[lane])
        v_des = rng.uniform(cfg.vehicle_speed_min, cfg.vehicle_speed_max)
        s = rng.uniform(2.0, max(2.5, length - style.crossing_width - 8.0))
        room = max(length - s - style.crossing_width - 8.0, 0.0)
        v0 = min(v_des * rng.uniform(0.5, 1.0), np.sqrt(2 * cfg.comfort_decel * room))
        if lane in ego_off and -EGO_CLEAR_BEHIND < ego_off[lane] + s - ego.s0 < EGO_CLEAR_AHEAD:
            continue
        if any(abs(s - s2) < 6.0 + lengths[i] + 1.2 * max(v0, v2) for s2, v2 in placed.get(lane, [])):
            continue
        placed.setdefault(lane, []).append((s, v0))
        seq = _lane_walk(rng, town, lane, s + cfg.vehicle_speed_max * cfg.duration_s + 30.0)
        out.polylines.append(np.concatenate([lanes_xy[j] for j in seq]))
        out.entries.append(chain_lanes(seq, town.lane_length))
        out.s0.append(s)
        out.v0.append(v0)
        out.v_des.append(v_des)
        out.length.append(lengths[i])
        out.width.append(widths[i])
    for name in ("s0", "v0", "v_des", "length", "width"):
        setattr(out, name, np.asarray(getattr(out, name), dtype=np.float64))
    return out


def interp_xy(poly: np.ndarray, s: float) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    return np.array([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])])


def place_parked(rng: np.random.Generator, town: Town, cfg: TrafficConfig, ego: EgoPlan) -> Parked:
    """Cars and vans on free parking slots near the ego start."""
    slots = town.roads.parking
    if not slots or cfg.num_parked == 0:
        return Parked(np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    slots = np.concatenate(slots)
    n = min(cfg.num_parked, len(slots))
    pick = rng.choice(
        len(slots),
        size=n,
        replace=False,
        p=_near_weights(slots[:, :2], interp_xy(ego.polyline, ego.s0), cfg.spawn_scale),
    )
    pose = slots[pick].copy()
    pose[:, 2] += rng.uniform(-0.03, 0.03, n)
    no_trucks = TrafficConfig(truck_prob=0.0, van_prob=cfg.van_prob)
    length, width = vehicle_sizes(rng, no_trucks, n)
    return Parked(pose, length, width)


def spawn_pedestrians(
    rng: np.random.Generator, town: Town, style: TownStyle, cfg: TrafficConfig, ego: EgoPlan
) -> Pedestrians:
    """Pedestrians on sidewalks (``sidewalk_offset`` beyond the curb); a share of them walk to
    the crossing at one end of their road, cross it and walk back on the other side."""
    net, cw = town.network, style.crossing_width
    mids = np.array([ref[len(ref) // 2] for ref in net.reference])
    roads = rng.choice(
        len(mids),
        size=cfg.num_pedestrians,
        p=_near_weights(mids, interp_xy(ego.polyline, ego.s0), cfg.spawn_scale),
    )
    crossings_of: dict[int, list[int]] = {}
    for c, (e, _) in enumerate(town.roads.crossing_road):
        crossings_of.setdefault(e, []).append(c)
    out = Pedestrians([], [], [], [], [], [], [])
    steps = int(round(cfg.duration_s / cfg.dt)) + 1
    for e in roads:
        frame = town.roads.frames[e]
        half, length = float(net.half_width[e]), frame.length
        lateral = rng.choice([-1.0, 1.0]) * (half + style.sidewalk_offset)
        s_a = rng.uniform(cw + 2.0, length - cw - 2.0)
        cross = crossings_of.get(int(e), [])
        crossing, gate, gate_end = -1, 0.0, 0.0
        if cross and rng.random() < cfg.ped_cross_prob:
            crossing = int(rng.choice(cross))
            end = town.roads.crossing_road[crossing][1]
            s_e = cw / 2 if end == 0 else length - cw / 2
            back = s_e + (1.0 if end == 0 else -1.0) * rng.uniform(15.0, 40.0)
            walk = frame.points(np.linspace(s_a, s_e, 6), lateral)
            back_walk = frame.points(np.linspace(s_e, np.clip(back, cw / 2, length - cw / 2), 6), -lateral)
            poly = np.concatenate([walk, back_walk])
            walked = float(np.linalg.norm(np.diff(walk, axis=0), axis=1).sum())
            gate = walked + style.sidewalk_offset - GATE_CLEARANCE
            gate_end = walked + style.sidewalk_offset + 2 * half + GATE_CLEARANCE
        else:
            s_b = cw / 2 + 1.0 if rng.random() < 0.5 else length - cw / 2 - 1.0
            poly = frame.points(np.linspace(s_a, s_b, 6), lateral)
        out.polylines.append(poly)
        out.crossing.append(crossing)
        out.gate.append(gate)
        out.gate_end.append(gate_end)
        out.speed.append(rng.uniform(cfg.ped_speed_min, cfg.ped_speed_max))
        out.spawn.append(int(rng.integers(0, steps // 2)) if rng.random() < cfg.ped_late_prob else 0)
        out.size.append(rng.uniform(*PED_SIZE))
    out.speed, out.gate, out.gate_end, out.size = (
        np.asarray(x, dtype=np.float64) for x in (out.speed, out.gate, out.gate_end, out.size)
    )
    out.spawn, out.crossing = np.asarray(out.spawn, dtype=np.int64), np.asarray(out.crossing, dtype=np.int64)
    return out
