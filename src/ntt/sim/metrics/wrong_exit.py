"""Wrong exit: the ego left the route's road sequence at a junction (no nuPlan counterpart; the
route-following check of the procedural towns, whose routes turn at junctions).

The ego's lane at each step is the one :func:`ntt.sim.metrics.lanes.assign_lanes` gives its
centre. A **wrong exit** is a stretch of consecutive steps on lanes that are not junction
connectors and whose road (``MapData.lane_road``) is none of the roads of ``Route.lanes``,
entered directly from a junction connector (steps on no lane are skipped), along which the ego
drove at least ``wrong_exit_min_m``. A drive whose route has no lanes has no wrong exit."""

from __future__ import annotations

import numpy as np

from ntt.sim.metrics.config import ClosedLoopMetricConfig
from ntt.sim.metrics.lanes import LaneMap


def wrong_exit(
    lane: np.ndarray, xy: np.ndarray, lm: LaneMap, route_lanes: list[int], cfg: ClosedLoopMetricConfig
) -> float:
    """1.0 when the drive (lane (T,) from :func:`assign_lanes`, xy (T, 2) the ego centre) makes a
    wrong exit, else 0.0."""
    if len(route_lanes) == 0:
        return 0.0
    route_roads = set(lm.road[np.asarray(route_lanes)].tolist())
    step_m = np.concatenate([[0.0], np.hypot(*np.diff(xy, axis=0).T)])
    previous = -1  # the last lane the ego was on
    run_m = None  # distance driven on an off-route road entered from a connector, None outside one
    for t in np.flatnonzero(lane >= 0):
        here = int(lane[t])
        off_route = not lm.is_connector[here] and int(lm.road[here]) not in route_roads
        if not off_route:
            run_m = None
        elif run_m is None and previous >= 0 and lm.is_connector[previous]:
            run_m = 0.0
        elif run_m is not None:
            run_m += step_m[t]
            if run_m >= cfg.wrong_exit_min_m:
                return 1.0
        previous = here
    return 0.0
