"""Static objects beside the roads near the ego's drive (:mod:`.near_ego`): roadworks (traffic
cones and barriers, class obstacle) and bicycle racks (parked bicycles, class cyclist). Global
frame, meters, radians.

Everything stands beyond the curb, off the drivable area and clear of the pedestrians' walking
line (``sidewalk_offset`` beyond the curb, pedestrians at most ``PED_REACH`` wide on each side):

- a *roadworks* site is a row of cones along the curb (``CONE_OFFSET`` beyond it, every
  ``cone_spacing`` m over ``works_length_*``) with barriers along the road behind them;
- a *bicycle rack* holds 1 to ``RACK_MAX`` bicycles side by side, perpendicular to the road,
  beyond the walking line.

Sites lie on road sides near the drive, at least ``END_CLEARANCE`` from the road's ends (its
crossings and junction mouths); sites of one scenario may overlap one another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.procedural.near_ego import Drive
from ntt.scenario.procedural.style import TownStyle, TrafficConfig
from ntt.scenario.procedural.town import Town
from ntt.vocabulary import CYCLIST, OBSTACLE

CONE_SIZE = (0.35, 0.45)  # cone footprint side (m), uniform
CONE_OFFSET = 0.3  # cone centres beyond the curb (m)
BARRIER_LENGTH = (1.8, 2.5)  # barrier length along the road (m), uniform
BARRIER_WIDTH = 0.4
BARRIER_OFFSET = 0.8  # barrier centres beyond the curb (m)
BARRIER_SPACING = 3.0  # one barrier per this much of a site's length (m), at least one
BICYCLE_LENGTH = (1.6, 1.9)  # (m), uniform
BICYCLE_WIDTH = (0.5, 0.7)
BICYCLE_SPACING = 0.8  # between neighbouring bicycles of a rack (m)
RACK_MAX = 4  # bicycles per rack: uniform in 1 .. RACK_MAX
PED_REACH = 0.35  # half the largest pedestrian box side (m)
END_CLEARANCE = 6.0  # sites keep this far from both ends of their road, crossings included (m)


@dataclass
class StreetObjects:
    """K static objects: pose (K, 3) x, y, yaw; length, width (K,) m; cls (K,) agent class."""

    pose: np.ndarray
    length: np.ndarray
    width: np.ndarray
    cls: np.ndarray


def _sites(
    rng: np.random.Generator, town: Town, style: TownStyle, drive: Drive, length: np.ndarray
) -> list[tuple[int, float, float, float]]:
    """(road, arc length of the site start, side +1 left / -1 right, site length) of up to
    len(length) sites of ``length`` (m) on road sides near the drive: a site is drawn among the
    reference points near the drive and dropped where its road has no room for it."""
    frames = town.roads.frames
    margin = style.crossing_width + END_CLEARANCE
    road = np.concatenate([np.full(len(f.ref), e) for e, f in enumerate(frames)])
    s = np.concatenate([f.cum for f in frames])
    room = np.array([f.length for f in frames])[road] - margin - s
    ok = np.flatnonzero((s >= margin) & drive.near(np.concatenate([f.ref for f in frames])))
    if len(ok) == 0:
        return []
    at, side = rng.choice(ok, size=len(length)), rng.choice([-1.0, 1.0], size=len(length))
    return [
        (int(road[k]), float(s[k]), float(d), float(n))
        for k, d, n in zip(at, side, length, strict=True)
        if room[k] >= n
    ]


def _along(town: Town, road: int, s: np.ndarray, lateral: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (len(s), 2) at arc lengths s of a road's reference, shifted ``lateral`` to its left,
    and the reference heading there (rad)."""
    frame = town.roads.frames[road]
    xy = frame.points(s, lateral)
    d = frame.points(s + 0.5, 0.0) - frame.points(s - 0.5, 0.0)
    return xy, np.arctan2(d[:, 1], d[:, 0])


def place_street_objects(
    rng: np.random.Generator, town: Town, style: TownStyle, cfg: TrafficConfig, drive: Drive
) -> StreetObjects:
    """``num_works`` roadworks and ``num_bike_racks`` bicycle racks near the drive (see the
    module docstring)."""
    half = town.network.half_width
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]] = []
    works_len = rng.uniform(cfg.works_length_min, cfg.works_length_max, cfg.num_works)
    for e, s0, side, span in _sites(rng, town, style, drive, works_len):
        s = s0 + np.arange(0.0, span + 1e-6, cfg.cone_spacing)
        xy, yaw = _along(town, e, s, side * (half[e] + CONE_OFFSET))
        size = rng.uniform(*CONE_SIZE, len(s))
        parts.append((xy, yaw, size, size, OBSTACLE))
        n_bar = max(1, int(span // BARRIER_SPACING))
        length = rng.uniform(*BARRIER_LENGTH, n_bar)
        s = s0 + (np.arange(n_bar) + 0.5) * span / n_bar
        xy, yaw = _along(town, e, s, side * (half[e] + BARRIER_OFFSET))
        parts.append((xy, yaw, length, np.full(n_bar, BARRIER_WIDTH), OBSTACLE))
    rack_len = (rng.integers(1, RACK_MAX + 1, cfg.num_bike_racks) - 1) * BICYCLE_SPACING
    lateral = style.sidewalk_offset + PED_REACH + BICYCLE_LENGTH[1] / 2 + 0.1  # clear of the walkers
    for e, s0, side, span in _sites(rng, town, style, drive, rack_len):
        s = s0 + np.arange(0.0, span + 1e-6, BICYCLE_SPACING)
        xy, yaw = _along(town, e, s, side * (half[e] + lateral))
        length = rng.uniform(*BICYCLE_LENGTH, len(s))
        width = rng.uniform(*BICYCLE_WIDTH, len(s))
        parts.append((xy, yaw + np.pi / 2 * rng.choice([-1.0, 1.0]), length, width, CYCLIST))
    if not parts:
        return StreetObjects(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
    pose = np.concatenate([np.concatenate([xy, yaw[:, None]], 1) for xy, yaw, *_ in parts])
    return StreetObjects(
        pose,
        np.concatenate([p[2] for p in parts]),
        np.concatenate([p[3] for p in parts]),
        np.concatenate([np.full(len(p[2]), p[4], dtype=np.int64) for p in parts]),
    )
