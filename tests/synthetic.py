"""Hand-made scenarios for tests: a tiny map and tracks built by hand (global frame, meters).

Import from a test as ``from synthetic import straight_road_scenario, turn_scenario`` (pytest puts
tests/ on sys.path). Right-hand traffic, lanes 3.5 m wide, dt 0.1 s, key frames every 5 steps.

``straight_road_scenario``: a two-way road along +x (x in [-50, 450]); eastbound lanes 0..4 at
y = -1.75 (100 m pieces chained by successors), westbound lanes 5..9 at y = +1.75; one road id.
Divider y = 0, boundaries y = +-3.5, a crossing x in [58, 62]. The ego drives east at y = -1.75.

``turn_scenario``: road 0 along x (x <= -10), a junction, road 2 north (y >= 10), road 3 east
(x >= 10). Lanes: 0 east on road 0, 1 the left-turn connector (quarter circle, radius 11.75 m),
2 north, 3 the straight connector, 4 east on road 3, 5 west on road 0, 6 south on road 2.
The ego turns left (0 -> 1 -> 2); the route turns too, or goes straight (0 -> 3 -> 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.geometry import arc_length, interpolate_at
from ntt.scenario.schema import EgoTrack, MapData, Route, Scenario, Tracks
from ntt.vocabulary import CYCLIST, PEDESTRIAN, VEHICLE

DT, HALF = 0.1, 1.75


@dataclass
class Mover:
    """Something moving along ``path`` (N, 2) from arc length ``s0`` at constant ``speed``."""

    path: np.ndarray
    s0: float
    speed: float
    length: float = 4.5
    width: float = 1.9
    cls: int = VEHICLE


def _seg(a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    return np.array([a, b], dtype=np.float64)


def _chain(lanes: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([lanes[0]] + [p[1:] for p in lanes[1:]])


def drive(m: Mover, T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """xy (T, 2), yaw (T,), vel (T, 2) of a mover (it stops at the path's end)."""
    s = m.s0 + m.speed * DT * np.arange(T)
    xy = interpolate_at(m.path, s)
    sc = np.clip(s, 0.5, arc_length(m.path)[-1] - 0.5)
    d = interpolate_at(m.path, sc + 0.5) - interpolate_at(m.path, sc - 0.5)
    return xy, np.arctan2(d[:, 1], d[:, 0]), np.gradient(xy, DT, axis=0)


def build(
    map_: MapData, ego: Mover, agents: list[Mover], route_lanes: list[int], T: int, sid: str
) -> Scenario:
    """Assemble a Scenario (every agent valid at every step)."""
    tracks = [drive(a, T) for a in agents] or [(np.zeros((0, T, 2)), np.zeros((0, T)), np.zeros((0, T, 2)))]
    A = len(agents)
    exy, eyaw, evel = drive(ego, T)
    return Scenario(
        scenario_id=sid,
        source="procedural",
        dt=DT,
        map=map_,
        agents=Tracks(
            xy=np.stack([t[0] for t in tracks]).reshape(A, T, 2),
            yaw=np.stack([t[1] for t in tracks]).reshape(A, T),
            vel=np.stack([t[2] for t in tracks]).reshape(A, T, 2),
            length=np.array([a.length for a in agents]),
            width=np.array([a.width for a in agents]),
            cls=np.array([a.cls for a in agents], dtype=np.int64),
            valid=np.ones((A, T), dtype=bool),
            ids=[f"a{i}" for i in range(A)],
        ),
        ego=EgoTrack(xy=exy, yaw=eyaw, vel=evel),
        route=Route(lanes=list(route_lanes), polyline=_chain([map_.lanes[i] for i in route_lanes])),
        meta={"keyframe_stride": 5, "file": f"synthetic/{sid}"},
    )


def _map(lanes, succ, road, connector, dividers, boundaries, crossings, drivable) -> MapData:
    n = len(lanes)
    return MapData(
        lanes=lanes,
        lane_width=np.full(n, 2 * HALF),
        lane_successors=succ,
        lane_left=np.full(n, -1),
        lane_right=np.full(n, -1),
        lane_road=np.asarray(road),
        lane_is_connector=np.asarray(connector, dtype=bool),
        dividers=dividers,
        divider_solid=np.zeros(len(dividers), dtype=bool),
        boundaries=boundaries,
        crossings=crossings,
        drivable=drivable,
    )


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def straight_road_scenario(
    num_agents: int = 4, T: int = 200, ego_speed: float = 10.0, seed: int = 0
) -> Scenario:
    """The straight two-way road. Agents 0..3: a car ahead in the ego lane, an oncoming car, a
    pedestrian on the right sidewalk, a parked car far ahead; more are drawn from ``seed``."""
    xs = np.arange(-50.0, 451.0, 100.0)
    east = [_seg((a, -HALF), (b, -HALF)) for a, b in zip(xs[:-1], xs[1:], strict=True)]
    west = [_seg((b, HALF), (a, HALF)) for a, b in zip(xs[:-1], xs[1:], strict=True)][::-1]
    succ = [[i + 1] for i in range(4)] + [[]] + [[i + 1] for i in range(5, 9)] + [[]]
    m = _map(
        east + west,
        succ,
        np.zeros(10, int),
        np.zeros(10, bool),
        dividers=[_seg((-50, 0), (450, 0))],
        boundaries=[_seg((-50, -3.5), (450, -3.5)), _seg((-50, 3.5), (450, 3.5))],
        crossings=[_rect(58, 62, -3.5, 3.5)],
        drivable=[_rect(-50, 450, -3.5, 3.5)],
    )
    e_path, w_path = _chain(east), _chain(west)
    agents = [
        Mover(e_path, 65.0, 10.0),
        Mover(w_path, 300.0, 10.0),
        Mover(_seg((0, -5.0), (450, -5.0)), 60.0, 1.4, 0.6, 0.6, PEDESTRIAN),
        Mover(e_path, 350.0, 0.0),
    ][:num_agents]
    rng = np.random.default_rng(seed)
    for _ in range(num_agents - len(agents)):
        kind = rng.integers(3)
        path = [e_path, w_path, _seg((-50, 5.0), (450, 5.0))][kind]
        size = (4.5, 1.9, VEHICLE) if kind < 2 else (1.8, 0.7, CYCLIST)
        agents.append(Mover(path, rng.uniform(0, 400), rng.uniform(0, 12), *size))
    return build(m, Mover(e_path, 50.0, ego_speed), agents, list(range(5)), T, "straight")


def turn_scenario(route_turns: bool = True, T: int = 200, ego_speed: float = 8.0) -> Scenario:
    """The junction; the ego turns left. ``route_turns=False``: the route goes straight instead."""
    r = 10.0 + HALF
    th = np.linspace(-np.pi / 2, 0.0, 25)
    lanes = [
        _seg((-150, -HALF), (-10, -HALF)),
        np.stack([-10 + r * np.cos(th), 10 + r * np.sin(th)], 1),
        _seg((HALF, 10), (HALF, 150)),
        _seg((-10, -HALF), (10, -HALF)),
        _seg((10, -HALF), (150, -HALF)),
        _seg((-10, HALF), (-150, HALF)),
        _seg((-HALF, 150), (-HALF, 10)),
    ]
    m = _map(
        lanes,
        [[1, 3], [2], [], [4], [], [], []],
        [0, 1, 2, 1, 3, 0, 2],
        [False, True, False, True, False, False, False],
        dividers=[_seg((-150, 0), (-10, 0)), _seg((0, 10), (0, 150)), _seg((10, 0), (150, 0))],
        boundaries=[
            _seg((-150, -3.5), (-10, -3.5)),
            _seg((-150, 3.5), (-10, 3.5)),
            _seg((-3.5, 10), (-3.5, 150)),
            _seg((3.5, 10), (3.5, 150)),
            _seg((10, -3.5), (150, -3.5)),
            _seg((10, 3.5), (150, 3.5)),
        ],
        crossings=[_rect(-3.5, 3.5, 12, 16)],
        drivable=[_rect(-150, -10, -3.5, 3.5), _rect(-10, 10, -3.5, 10), _rect(-3.5, 3.5, 10, 150)]
        + [_rect(10, 150, -3.5, 3.5)],
    )
    agents = [
        Mover(lanes[4], 30.0, 0.0),
        Mover(lanes[5], 20.0, 9.0),
        Mover(_seg((-60, -5.0), (-60, 5.0)), 0.0, 1.2, 0.6, 0.6, PEDESTRIAN),
    ]
    route = [0, 1, 2] if route_turns else [0, 3, 4]
    return build(m, Mover(_chain(lanes[:3]), 70.0, ego_speed), agents, route, T, "turn")
