"""Traffic side: a scenario reflected across its global x axis (y -> -y).

The reflection of a right-hand-traffic drive is a left-hand-traffic drive (Singapore, the UK,
Japan; about half of nuScenes is recorded in Singapore) of the same physics: every position and
velocity gets its y negated, every heading its sign (yaw -> -yaw), so does the ego's measured
yaw rate (its speed and acceleration along the heading stay), and a lane's left neighbour
becomes its right one. Lanes keep their driving direction, so the lane graph (successors, roads,
connectors) is unchanged; polygons keep their points (their winding reverses, which nothing
reads). Camera images cannot be reflected with the scene (a flipped image is not what a
mirrored camera rig would see), so a scenario with cameras is not mirrored. The procedural
world draws right-hand towns and mirrors a share of them (``TownStyle.left_hand_share``);
``meta["traffic_side"]`` says which a scenario is.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ntt.frames import wrap_angle
from ntt.scenario.schema import MapData, Route, Scenario

TRAFFIC_SIDES = ("right", "left")  # meta["traffic_side"] of a procedural scenario


def reflect(xy: np.ndarray) -> np.ndarray:
    """Points or vectors (..., 2) reflected across the x axis: (x, y) -> (x, -y) (a copy)."""
    out = np.array(xy, dtype=float, copy=True)
    out[..., 1] *= -1.0
    return out


def mirror_map(m: MapData) -> MapData:
    """The map reflected: every polyline and polygon, left and right lane neighbours swapped."""
    return dataclasses.replace(
        m,
        lanes=[reflect(p) for p in m.lanes],
        lane_left=m.lane_right.copy(),
        lane_right=m.lane_left.copy(),
        dividers=[reflect(p) for p in m.dividers],
        boundaries=[reflect(p) for p in m.boundaries],
        crossings=[reflect(p) for p in m.crossings],
        drivable=[reflect(p) for p in m.drivable],
    )


def mirror_scenario(s: Scenario) -> Scenario:
    """The scenario reflected across its global x axis (see the module docstring); its
    ``meta["traffic_side"]`` switches between "right" and "left" (a scenario without one is
    taken as right-hand). Raises ValueError for a scenario with cameras."""
    side = s.meta.get("traffic_side", TRAFFIC_SIDES[0])
    if side not in TRAFFIC_SIDES:
        raise ValueError(f"meta traffic_side must be one of {TRAFFIC_SIDES}, got {side!r}")
    if s.cameras is not None:
        raise ValueError(
            f"scenario {s.scenario_id} has cameras: its images cannot be mirrored with the scene "
            "(a flipped image is not what the reflected rig would see)"
        )
    a = s.agents
    agents = dataclasses.replace(a, xy=reflect(a.xy), yaw=wrap_angle(-a.yaw), vel=reflect(a.vel))
    ego = dataclasses.replace(
        s.ego,
        xy=reflect(s.ego.xy),
        yaw=wrap_angle(-s.ego.yaw),
        vel=reflect(s.ego.vel),
        status=None if s.ego.status is None else s.ego.status * np.array([1.0, 1.0, -1.0]),
    )
    return dataclasses.replace(
        s,
        map=mirror_map(s.map),
        agents=agents,
        ego=ego,
        route=Route(lanes=list(s.route.lanes), polyline=reflect(s.route.polyline), source=s.route.source),
        meta={**s.meta, "traffic_side": TRAFFIC_SIDES[1 - TRAFFIC_SIDES.index(side)]},
    )
