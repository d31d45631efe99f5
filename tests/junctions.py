"""Hand-built junctions for the decision-sample tests (global frame, meters; right-hand traffic,
lanes 3.5 m wide, dt 0.1 s, key frames every 5 steps). Import as ``from junctions import ...``.

The junction area is x, y in [-10, 10]. The approach road runs along y = -1.75 eastbound (lane 0,
x from -200 to -10) and y = +1.75 westbound (lane 1). Arms, each a two-way road 190 m long:

============  =========  ========  ===========  ======================================
arm           road id    outgoing  incoming     connector from lane 0 (turn)
============  =========  ========  ===========  ======================================
west          0          lane 0    lane 1       7: U-turn into lane 1 (not an exit)
east          1          lane 2    lane 3       8: straight, (-10, -1.75) -> (10, -1.75)
north         2          lane 4    lane 5       9: left, quarter circle about (-10, 10)
south         3          lane 6    lane 11      10: right, quarter circle about (-10, -10)
============  =========  ========  ===========  ======================================

:func:`junction_map` with ``east_arm=False`` is the T junction: lanes 2, 3 and connector 8 keep
their indices, but lane 0 lists only the connectors 9, 10 and 7 as successors. Connectors are road
4 (the junction). The ego starts at x = ``start_x`` on lane 0 and drives the route at ``speed``;
its route's junction entry is at arc length 190 m of the route polyline.
"""

from __future__ import annotations

import numpy as np
from synthetic import HALF, Mover, _chain, _rect, _seg, build

from ntt.scenario.schema import MapData, Scenario

LANE_IN, LANE_BACK = 0, 1
EAST, NORTH, SOUTH = 2, 4, 6  # exit lanes
U_TURN, STRAIGHT, LEFT, RIGHT = 7, 8, 9, 10  # connectors from lane 0
ENTRY_S = 190.0  # arc length of the junction entry (-10, -1.75) along any route from lane 0
ROADS = {EAST: 1, NORTH: 2, SOUTH: 3}


def _arc(centre: tuple[float, float], r: float, a0: float, a1: float, n: int = 17) -> np.ndarray:
    th = np.radians(np.linspace(a0, a1, n))
    return np.stack([centre[0] + r * np.cos(th), centre[1] + r * np.sin(th)], 1)


def junction_map(east_arm: bool = True) -> MapData:
    """The four-way junction (``east_arm=False``: the T junction)."""
    lanes = [
        _seg((-200, -HALF), (-10, -HALF)),  # 0 west arm, eastbound (approach)
        _seg((-10, HALF), (-200, HALF)),  # 1 west arm, westbound
        _seg((10, -HALF), (200, -HALF)),  # 2 east arm, eastbound
        _seg((200, HALF), (10, HALF)),  # 3 east arm, westbound
        _seg((HALF, 10), (HALF, 200)),  # 4 north arm, northbound
        _seg((-HALF, 200), (-HALF, 10)),  # 5 north arm, southbound
        _seg((-HALF, -10), (-HALF, -200)),  # 6 south arm, southbound
        _arc((-10, 0), HALF, -90, 90),  # 7 U-turn 0 -> 1
        _seg((-10, -HALF), (10, -HALF)),  # 8 straight 0 -> 2
        _arc((-10, 10), 10 + HALF, -90, 0),  # 9 left 0 -> 4
        _arc((-10, -10), 10 - HALF, 90, 0),  # 10 right 0 -> 6
        _seg((HALF, -200), (HALF, -10)),  # 11 south arm, northbound
    ]
    succ: list[list[int]] = [[] for _ in lanes]
    succ[0] = [STRAIGHT, LEFT, RIGHT, U_TURN] if east_arm else [LEFT, RIGHT, U_TURN]
    succ[U_TURN], succ[STRAIGHT], succ[LEFT], succ[RIGHT] = [1], [2], [4], [6]
    road = [0, 0, 1, 1, 2, 2, 3, 4, 4, 4, 4, 3]
    connector = [i in (U_TURN, STRAIGHT, LEFT, RIGHT) for i in range(len(lanes))]
    n = len(lanes)
    return MapData(
        lanes=lanes,
        lane_width=np.full(n, 2 * HALF),
        lane_successors=succ,
        lane_left=np.full(n, -1),
        lane_right=np.full(n, -1),
        lane_road=np.asarray(road),
        lane_is_connector=np.asarray(connector),
        dividers=[_seg((-200, 0), (-10, 0)), _seg((0, 10), (0, 200)), _seg((0, -10), (0, -200))],
        divider_solid=np.ones(3, dtype=bool),
        boundaries=[_seg((-200, -3.5), (-10, -3.5)), _seg((-200, 3.5), (-10, 3.5))],
        crossings=[],
        drivable=[_rect(-200, 200 if east_arm else 10, -3.5, 3.5), _rect(-3.5, 3.5, -200, 200)],
    )


def junction_scenario(
    route_exit: int = NORTH,
    east_arm: bool = True,
    start_x: float = -100.0,
    speed: float = 8.0,
    ego_path: np.ndarray | None = None,
    T: int = 200,
) -> Scenario:
    """The ego on lane 0 from x = ``start_x`` at ``speed``, its route through the connector to
    ``route_exit`` (EAST, NORTH or SOUTH); ``ego_path`` (N, 2) replaces the ego's path (the route's
    polyline by default), the ego starting on it at arc length ``start_x + 200``."""
    m = junction_map(east_arm)
    via = {EAST: STRAIGHT, NORTH: LEFT, SOUTH: RIGHT}[route_exit]
    route = [LANE_IN, via, route_exit]
    path = _chain([m.lanes[i] for i in route]) if ego_path is None else ego_path
    kind = "four_way" if east_arm else "t_junction"
    return build(m, Mover(path, start_x + 200.0, speed), [], route, T, f"{kind}_{route_exit}")


def turning_ego_path() -> np.ndarray:
    """An ego path that leaves lane 0 at x = -25 on a left arc of radius 15 m (centre (-25, 13.25))
    before the junction entry, then runs north."""
    return _chain(
        [
            _seg((-200, -HALF), (-25, -HALF)),
            _arc((-25, 15 - HALF), 15.0, -90, 0, 49),
            _seg((-10, 15 - HALF), (-10, 200)),
        ]
    )
