"""The Scenario: one schema for a whole drive, whatever its source.

All coordinates are in the scenario's **global frame** (meters, radians; see :mod:`ntt.frames`).
Time runs at a fixed ``dt`` (0.1 s); ``T`` is the number of steps.

Every source (procedural towns, ScenarioNet pickles, nuScenes) produces this and nothing else;
:func:`ntt.scenario.validate.validate_scenario` checks its invariants before a sample is built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH


@dataclass
class MapData:
    """Vector map.

    lanes            list of L centerlines, each (N_i, 2), in driving direction
    lane_width       (L,) meters
    lane_successors  list of L lists of lane indices that continue lane i (lane graph)
    lane_left        (L,) index of the same-direction neighbour on the left, -1 if none
    lane_right       (L,) index of the same-direction neighbour on the right, -1 if none
    lane_road        (L,) road-segment id: lanes of one road (both directions) or one junction
                     share it; the road-level route and the navigation path use it
    lane_is_connector (L,) bool, True for lanes through a junction
    dividers         list of lane / road dividers, each (N, 2)
    divider_solid    (len(dividers),) bool: solid (no crossing) vs dashed
    boundaries       list of road boundaries (curbs, drivable-area edges), each (N, 2)
    crossings        list of pedestrian-crossing polygons, each (N, 2), not closed
    drivable         list of polygons (N, 2) whose union is the drivable area
    """

    lanes: list[np.ndarray]
    lane_width: np.ndarray
    lane_successors: list[list[int]]
    lane_left: np.ndarray
    lane_right: np.ndarray
    lane_road: np.ndarray
    lane_is_connector: np.ndarray
    dividers: list[np.ndarray]
    divider_solid: np.ndarray
    boundaries: list[np.ndarray]
    crossings: list[np.ndarray]
    drivable: list[np.ndarray]

    @property
    def num_lanes(self) -> int:
        return len(self.lanes)

    def lane_predecessors(self) -> list[list[int]]:
        pred: list[list[int]] = [[] for _ in self.lanes]
        for i, succ in enumerate(self.lane_successors):
            for j in succ:
                pred[j].append(i)
        return pred


@dataclass
class Tracks:
    """Agent tracks over T steps (A agents). Invalid steps hold arbitrary finite values.

    xy      (A, T, 2) box centre       yaw   (A, T) heading
    vel     (A, T, 2) velocity (m/s, global frame)
    length  (A,) meters                width (A,) meters
    cls     (A,) int, index into AGENT_CLASSES
    valid   (A, T) bool
    ids     list of A source ids (strings)
    """

    xy: np.ndarray
    yaw: np.ndarray
    vel: np.ndarray
    length: np.ndarray
    width: np.ndarray
    cls: np.ndarray
    valid: np.ndarray
    ids: list[str] = field(default_factory=list)

    @property
    def num_agents(self) -> int:
        return int(self.xy.shape[0])


@dataclass
class EgoTrack:
    """The ego vehicle: xy (T, 2), yaw (T,), vel (T, 2); box length x width (m). Always valid.

    status (T, 3) or None: **EGO STATUS (LEAK)** measured by the vehicle itself (nuScenes: the
    CAN bus), per step: speed (m/s, along the heading), acceleration (m/s^2, along the heading),
    yaw rate (rad/s). None: the sample builder estimates them from the poses
    (:func:`ntt.sample.builder.ego_status`)."""

    xy: np.ndarray
    yaw: np.ndarray
    vel: np.ndarray
    length: float = EGO_LENGTH
    width: float = EGO_WIDTH
    status: np.ndarray | None = None


@dataclass
class Route:
    """The ego's route for the whole drive, start to end.

    lanes     lane indices in driving order (may be empty where the source has no lane route)
    polyline  (R, 2) the drive's path from start to destination (global frame)
    source    where it comes from: one of ``ntt.vocabulary.ROUTE_SOURCES``
    """

    lanes: list[int]
    polyline: np.ndarray
    source: str = "planned"


@dataclass
class CameraRig:
    """The surround cameras at the key frames, for a camera encoder; images are files, decoded
    only on demand. K key frames, C cameras (nuScenes: 6), frames as nuScenes defines them:

    channels    C camera names (``CAM_FRONT`` ...)
    steps       (K,) the scenario steps of the key frames
    paths       K lists of C image files (absolute paths)
    intrinsics  (K, C, 3, 3) pinhole matrices (pixels)
    sensor2ego  (K, C, 4, 4) camera frame -> the vehicle frame (rear axle) at the image's time
    ego2global  (K, C, 4, 4) that vehicle frame -> the global frame (3-D, meters)
    """

    channels: tuple[str, ...]
    steps: np.ndarray
    paths: list[list[str]]
    intrinsics: np.ndarray
    sensor2ego: np.ndarray
    ego2global: np.ndarray


@dataclass
class Scenario:
    """A whole drive: map, agents, ego and route at a fixed dt (cameras: where the source has them)."""

    scenario_id: str
    source: str  # "procedural" | "scenarionet" | "nuscenes"
    dt: float
    map: MapData
    agents: Tracks
    ego: EgoTrack
    route: Route
    meta: dict = field(default_factory=dict)  # town style, seed, file name, map name ...
    cameras: CameraRig | None = None

    @property
    def num_steps(self) -> int:
        return int(self.ego.xy.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_steps - 1) * self.dt
