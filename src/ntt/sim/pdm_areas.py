"""Where PDM-Closed's simulated proposals drive: tuplan_garage's ``PDMScorer._calculate_ego_area``
(in several lanes, off the drivable area, in oncoming traffic) on this project's map.

tuplan_garage tests the ego's corners and centre against the map's lane, lane-connector and
drivable-area polygons. The procedural maps have lane centerlines with widths and drivable
polygons instead, so each flag uses the drive metrics' definition (:mod:`ntt.sim.metrics`):

- ``spans_lanes``: the corners are not in one lane or two connected ones, or one is off every
  lane (:func:`ntt.sim.metrics.lanes.in_one_lane`; tuplan_garage: corners in more than one lane
  polygon and no polygon holds all four);
- ``off_drivable``: a corner farther than the drivable tolerance from the drivable polygons
  (:func:`ntt.sim.metrics.drivable.on_drivable`; tuplan_garage: a corner in no polygon); a corner
  on a lane is on them (the lanes lie on the drivable area), so only the others are tested;
- ``in_junction``: the centre on a junction connector (nuPlan's intersection layer);
- ``oncoming``: the centre on no lane of the route's direction (the route's lanes and their
  same-direction neighbours; tuplan_garage: on no lane of the route's roadblocks).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ntt.scenario.schema import MapData, Route
from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.drivable import on_drivable as on_points
from ntt.sim.metrics.lanes import in_one_lane, lane_map, project_on_lanes


@dataclass
class EgoAreas:
    """Per proposal pose (R, P, T) bool: spans_lanes, off_drivable, in_junction, oncoming (see the
    module docstring)."""

    spans_lanes: np.ndarray
    off_drivable: np.ndarray
    in_junction: np.ndarray
    oncoming: np.ndarray


def route_direction_lanes(m: MapData, route: Route) -> np.ndarray:
    """The route's lanes and, transitively, their left and right same-direction neighbours."""
    found, todo = set(), list(route.lanes)
    while todo:
        lane = int(todo.pop())
        if lane < 0 or lane in found:
            continue
        found.add(lane)
        todo += [int(m.lane_left[lane]), int(m.lane_right[lane])]
    return np.array(sorted(found), dtype=np.int64)


def on_corners(corners: np.ndarray, polygons: list[np.ndarray], tolerance: float) -> np.ndarray:
    """(N, 4) bool: each corner of ``corners`` (N, 4, 2) on the drivable ``polygons``."""
    return on_points(corners.reshape(-1, 2), polygons, tolerance).reshape(corners.shape[:-1])


def ego_areas(
    maps: Sequence[MapData],
    route_lanes: Sequence[np.ndarray],
    corners: np.ndarray,
    centres: np.ndarray,
    cfg: ClosedLoopMetricConfig,
) -> EgoAreas:
    """The areas of R routes' proposal poses: ``corners`` (R, P, T, 4, 2) and ``centres``
    (R, P, T, 2) of the ego box (m, global) on each route's map, ``route_lanes`` from
    :func:`route_direction_lanes`."""
    shape = centres.shape[:-1]
    out = EgoAreas(*(np.zeros(shape, dtype=bool) for _ in range(4)))
    for r, (m, lanes) in enumerate(zip(maps, route_lanes, strict=True)):
        box = corners[r].reshape(-1, 4, 2)  # (P T, 4, 2)
        points = np.concatenate([box.reshape(-1, 2), centres[r].reshape(-1, 2)])
        lm = lane_map(m, points, 0.0)
        on = project_on_lanes(lm, points).on  # (N, L)
        n_box = box.shape[0]
        corner_on, centre_on = on[: 4 * n_box].reshape(n_box, 4, -1), on[4 * n_box :]
        out.spans_lanes[r] = ~in_one_lane(corner_on, lm.successor).reshape(shape[1:])
        out.in_junction[r] = (centre_on & lm.is_connector[None]).any(1).reshape(shape[1:])
        out.oncoming[r] = ~centre_on[:, lanes].any(1).reshape(shape[1:])
        on_drivable = corner_on.any(-1)  # (P T, 4): a lane lies on the drivable area
        test = ~on_drivable.all(-1)
        if test.any():
            on_drivable[test] = on_drivable[test] | on_corners(
                box[test], m.drivable, cfg.drivable_tolerance_m
            )
        out.off_drivable[r] = ~on_drivable.all(-1).reshape(shape[1:])
    return out
