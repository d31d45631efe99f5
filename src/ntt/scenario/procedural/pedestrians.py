"""Pedestrians on sidewalks (``sidewalk_offset`` beyond the curb) and crossings (global frame,
meters, m/s).

A share ``ped_near_frac`` starts on sidewalks near the ego's drive (:mod:`.near_ego`), the rest
town-wide (road weight ``exp(-distance to the ego start / spawn_scale)``). With probability
``ped_cross_prob`` a pedestrian walks to the crossing at the nearer end of its road (starting at
most ``ped_cross_reach`` before it, so that it gets there during the scenario), crosses it and
walks back on the other side; the others walk along their sidewalk towards one end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.procedural.near_ego import Drive, near_weights
from ntt.scenario.procedural.style import TownStyle, TrafficConfig
from ntt.scenario.procedural.town import Town

PED_SIZE = (0.5, 0.7)  # pedestrian box side (m), uniform
GATE_CLEARANCE = 0.7  # a pedestrian waits this far before the curb (m)
MOUTH_CLEARANCE = 2.0  # a pedestrian starts at least this far from a crossing (m)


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


def _starts(
    rng: np.random.Generator,
    town: Town,
    style: TownStyle,
    cfg: TrafficConfig,
    ego_xy: np.ndarray,
    drive: Drive,
) -> tuple[np.ndarray, np.ndarray]:
    """Road (P,) and arc length along its reference line (P,) of each pedestrian's start."""
    frames, cw = town.roads.frames, style.crossing_width
    ref = np.concatenate([f.ref for f in frames])
    road = np.concatenate([np.full(len(f.ref), e) for e, f in enumerate(frames)])
    s = np.concatenate([f.cum for f in frames])
    length = np.array([f.length for f in frames])
    inner = (s >= cw + MOUTH_CLEARANCE) & (s <= length[road] - cw - MOUTH_CLEARANCE)
    near = np.flatnonzero(inner & drive.near(ref))
    n_near = int(round(cfg.ped_near_frac * cfg.num_pedestrians)) if len(near) else 0
    pick = rng.choice(near, size=n_near) if n_near else np.zeros(0, np.int64)
    mids = np.array([f.ref[len(f.ref) // 2] for f in frames])
    far = rng.choice(
        len(frames), size=cfg.num_pedestrians - n_near, p=near_weights(mids, ego_xy, cfg.spawn_scale)
    )
    far_s = rng.uniform(cw + MOUTH_CLEARANCE, length[far] - cw - MOUTH_CLEARANCE)
    return np.concatenate([road[pick], far]), np.concatenate([s[pick], far_s])


def spawn_pedestrians(
    rng: np.random.Generator,
    town: Town,
    style: TownStyle,
    cfg: TrafficConfig,
    ego_xy: np.ndarray,
    drive: Drive,
) -> Pedestrians:
    """``num_pedestrians`` walkers (see the module docstring); ``ego_xy`` (2,) the ego start."""
    net, cw = town.network, style.crossing_width
    crossing_at: dict[tuple[int, int], int] = {tuple(rc): c for c, rc in enumerate(town.roads.crossing_road)}
    out = Pedestrians([], [], [], [], [], [], [])
    steps = int(round(cfg.duration_s / cfg.dt)) + 1
    for e, s_a in zip(*_starts(rng, town, style, cfg, ego_xy, drive), strict=True):
        e = int(e)
        frame = town.roads.frames[e]
        half, length = float(net.half_width[e]), frame.length
        lateral = rng.choice([-1.0, 1.0]) * (half + style.sidewalk_offset)
        ends = [end for end in (0, 1) if (e, end) in crossing_at]
        crossing, gate, gate_end = -1, 0.0, 0.0
        if ends and rng.random() < cfg.ped_cross_prob:
            end = min(ends, key=lambda k: s_a if k == 0 else length - s_a)
            crossing = crossing_at[(e, end)]
            sign = 1.0 if end == 0 else -1.0  # from the crossing into the road
            s_e = cw / 2 if end == 0 else length - cw / 2
            reach = rng.uniform(cw / 2 + MOUTH_CLEARANCE, max(cw / 2 + MOUTH_CLEARANCE, cfg.ped_cross_reach))
            s_a = s_e + sign * min(abs(s_a - s_e), reach)
            back = s_e + sign * rng.uniform(15.0, 40.0)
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
