"""A tiny nuScenes v1.0 data root written from procedural scenarios, in the schema that
nuscenes-devkit 1.2.0 reads (``NuScenes``, ``NuScenesMap``, ``NuScenesCanBus``), for the reader's
tests and benchmarks. Writing needs numpy, scipy, matplotlib and Pillow, not the devkit.

:func:`write_nuscenes_root` writes (scene name, Scenario) pairs as scenes of one location:

``<version>/*.json``                         the 13 tables
``maps/<md5>.png``                           the map table's semantic prior (a blank 10 x 10 mask)
``maps/expansion/<location>.json``           one map expansion (version 1.3) of all the scenes' maps
``samples/<CAM_*>/*.jpg``                    one tiny image per key frame and camera
``can_bus/<scene>_{pose,route,meta}.json``   for the scenes with CAN bus data

The LiDAR files are not written (their ``filename`` is set; nothing reads them).

Place
    Each scene is translated by its own ``offset`` (global = procedural xy + offset), so that the
    scenes' maps lie side by side along x, ``MAP_MARGIN`` apart, with every coordinate positive.
    z = 0 is the ground.
Time
    Key frame (sample) k is scenario step 5k, at t_k = t_0 + 0.5 k + U(-0.01, 0.01) s (integer
    microseconds); step 5k + j is at t_k + j (t_{k+1} - t_k) / 5 (:func:`scene_steps` maps times
    back to steps, linearly beyond the first and last key frames). A scene keeps the steps
    0 .. 5 (K - 1) of its scenario, K = floor((T - 1) / 5) + 1.
Ego
    ``ego_pose`` is the rear axle (the devkit's vehicle frame: x forward, y left, z up), the
    procedural ego the box centre: rear axle = centre - R(yaw) [REAR_AXLE_TO_CENTRE, 0]. Between
    steps the centre is interpolated linearly and the heading on the unwrapped angle.
Sensors
    LIDAR_TOP at 20 Hz: the key frames and the 9 sweeps between two, a sweep belonging to the
    sample after it (as nuScenes: the devkit interpolates a sweep's boxes from that sample's
    ``prev``). The six cameras once per key frame, a few ms off the LiDAR. Every sample data has
    its own ego pose (same token, as nuScenes).
Annotations
    Per key frame, every agent valid at its step whose centre is within ``ANNOTATION_RADIUS`` of
    the ego's; an instance is a run of consecutive annotated key frames (an agent that leaves and
    comes back is a new instance). Size in the devkit's w, l, h order.
Map
    Lanes -> ``lane``, connectors -> ``lane_connector``: polygon the +-width/2 strip, centerline
    one straight arcline path per polyline segment, connectivity from the lane graph. Solid
    dividers -> ``road_divider``, dashed -> ``lane_divider``; crossings -> ``ped_crossing``; each
    drivable polygon -> a ``drivable_area``; each road id -> a ``road_segment`` (the convex hull
    of its lanes' strips). Road boundaries have no nuScenes layer (the drivable area's outline is
    the boundary there).
CAN bus
    ``pose`` at 50 Hz from the first to the last key frame (:func:`can_signals`), ``route`` the
    scenario's route polyline, ``meta`` the pose messages' count, rate and time span.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
from matplotlib.path import Path as PolygonPath
from PIL import Image
from scipy.spatial import ConvexHull

from ntt.frames import KEYFRAME_DT, SIM_DT, STEPS_PER_KEYFRAME, wrap_angle
from ntt.geometry import unit_vectors
from ntt.scenario.nuscenes.cameras import CAMERAS
from ntt.scenario.nuscenes.devkit import TABLES
from ntt.scenario.nuscenes.tracks import LIDAR
from ntt.scenario.schema import EgoTrack, MapData, Scenario
from ntt.vocabulary import CYCLIST, EGO_LENGTH, OBSTACLE, PEDESTRIAN, VEHICLE

LOCATIONS = {  # the four nuScenes map locations -> the UTC offset (hours) of their logs' names
    "boston-seaport": -4,
    "singapore-onenorth": 8,
    "singapore-hollandvillage": 8,
    "singapore-queenstown": 8,
}
SCENE_NAME = re.compile(r"^scene-\d{4}$")  # the devkit's CAN bus API accepts no other names
VEHICLE_NAME = "n015"

# The Renault Zoe of nuScenes: length 4.084 m (EGO_LENGTH), wheelbase 2.588 m, rear overhang 0.657 m.
ZOE_REAR_OVERHANG = 0.657
REAR_AXLE_TO_CENTRE = EGO_LENGTH / 2 - ZOE_REAR_OVERHANG  # 1.385 m along the heading, rear axle -> centre

FIRST_UTIME = 1532402927647951  # microseconds: about the first key frame of the first scene (2018-07-24)
SCENE_SPACING_US = 3_600_000_000  # one log per scene, an hour apart
KEYFRAME_JITTER_S = 0.01  # key frame times: 0.5 s apart up to U(-jitter, jitter)
LIDAR_PERIODS_PER_KEYFRAME = 10  # LIDAR_TOP at 20 Hz
CAN_POSE_PERIOD_US = 20_000  # CAN bus pose messages at 50 Hz
ANNOTATION_RADIUS = 60.0  # m from the ego centre
MAP_MARGIN = 200.0  # m around and between the scenes' maps
STRAIGHT_RADIUS = 999.0  # m, the radius of the zero-length arcs of a straight arcline path

LIDAR_TRANSLATION = (0.943713, 0.0, 1.84023)  # m in the vehicle frame
LIDAR_YAW = -np.pi / 2  # LiDAR y = vehicle forward, x = vehicle right


@dataclass(frozen=True)
class CameraMount:
    """A camera in the vehicle frame: position (m), yaw of its optical axis (rad, 0 = forward,
    counter-clockwise) and the delay of its images after the LiDAR key frame (microseconds,
    negative: before)."""

    translation: tuple[float, float, float]
    yaw: float
    delay_us: int


MOUNTS = dict(  # per channel (ntt.scenario.nuscenes.cameras.CAMERAS): nuScenes-like placement
    zip(
        CAMERAS,
        (
            CameraMount((1.70, 0.016, 1.51), np.deg2rad(0.0), 2_000),  # CAM_FRONT
            CameraMount((1.55, -0.49, 1.50), np.deg2rad(-55.0), 6_000),  # CAM_FRONT_RIGHT
            CameraMount((1.52, 0.49, 1.51), np.deg2rad(55.0), -4_000),  # CAM_FRONT_LEFT
            CameraMount((0.03, 0.0, 1.58), np.deg2rad(180.0), -12_000),  # CAM_BACK
            CameraMount((1.04, 0.48, 1.56), np.deg2rad(110.0), -8_000),  # CAM_BACK_LEFT
            CameraMount((1.03, -0.48, 1.57), np.deg2rad(-110.0), 10_000),  # CAM_BACK_RIGHT
        ),
        strict=True,
    )
)
# The camera frame's axes in the vehicle frame of a forward camera (columns): x right, y down, z forward.
CAMERA_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
FOCAL_PER_WIDTH = 1266.417 / 1600  # the nuScenes front camera's focal length (pixels) per image width

CATEGORIES = {  # agent class -> nuScenes category
    VEHICLE: "vehicle.car",
    PEDESTRIAN: "human.pedestrian.adult",
    CYCLIST: "vehicle.bicycle",
    OBSTACLE: "movable_object.barrier",
}
CATEGORY_DESCRIPTIONS = {
    "vehicle.car": "Vehicle designed primarily for personal use.",
    "vehicle.truck": "Vehicles primarily designed to haul cargo.",
    "vehicle.bicycle": "Human or electric powered 2-wheeled vehicle designed to travel at lower speeds.",
    "human.pedestrian.adult": "Adult subcategory.",
    "movable_object.barrier": "Temporary road barrier placed in the scene in order to redirect traffic.",
    "movable_object.trafficcone": "All types of traffic cone.",
}
HEIGHTS = {VEHICLE: 1.7, PEDESTRIAN: 1.75, CYCLIST: 1.1, OBSTACLE: 1.0}  # box heights (m) by class
ATTRIBUTES = (
    "vehicle.moving",
    "vehicle.stopped",
    "vehicle.parked",
    "cycle.with_rider",
    "cycle.without_rider",
    "pedestrian.sitting_lying_down",
    "pedestrian.standing",
    "pedestrian.moving",
)
VISIBILITIES = (("1", "v0-40"), ("2", "v40-60"), ("3", "v60-80"), ("4", "v80-100"))
ANNOTATION_VISIBILITY = "4"
LIDAR_POINTS_AT_1M = 2000  # num_lidar_pts = this / (1 + distance), at least 1

MAP_LAYERS = (
    "polygon", "line", "node", "drivable_area", "road_segment", "road_block", "lane", "ped_crossing",
    "walkway", "stop_line", "carpark_area", "road_divider", "lane_divider", "traffic_light", "lane_connector",
)  # fmt: skip
MAP_VERSION = "1.3"


@dataclass
class SyntheticScene:
    """One written scene.

    scenario        the procedural source cut to the steps 0 .. 5 (K - 1) the scene covers, in
                    procedural coordinates; ``ego.status`` the CAN bus signals written
                    (:func:`can_signals`), None for a scene without CAN bus data
    offset          (2,) m: global (nuScenes) = procedural xy + offset
    keyframe_times  (K,) s: the samples' timestamps / 1e6
    lane_tokens     (L,) the lane / lane_connector token of each procedural lane
    instance_agent  instance token -> index of its agent in ``scenario.agents``
    """

    name: str
    token: str
    location: str
    offset: np.ndarray
    scenario: Scenario
    keyframe_times: np.ndarray
    can_bus: bool
    lane_tokens: list[str]
    instance_agent: dict[str, int]


def procedural_scenarios(
    n: int, seed0: int = 0, duration_s: float = 12.0, first_scene: int = 1
) -> list[tuple[str, Scenario]]:
    """``n`` (name, scenario) pairs: procedural seeds seed0 .. seed0 + n - 1 of ``duration_s`` s,
    named scene-<first_scene> onward (keep clear of the devkit's CAN bus blacklist, 161-176 and
    309-314, for scenes with CAN bus data)."""
    from ntt.scenario.procedural import TrafficConfig, generate_scenario

    traffic = TrafficConfig(duration_s=duration_s)
    return [(f"scene-{first_scene + i:04d}", generate_scenario(seed0 + i, traffic=traffic)) for i in range(n)]


def write_nuscenes_root(
    root: Path,
    scenes: Sequence[tuple[str, Scenario]],
    version: str = "v1.0-mini",
    *,
    location: str = "boston-seaport",
    can_bus: bool | Sequence[bool] = True,
    image_size: tuple[int, int] = (16, 9),
    seed: int = 0,
) -> list[SyntheticScene]:
    """Write ``scenes`` as a nuScenes data root under ``root`` (see the module docstring).
    ``can_bus``: for every scene or per scene; ``image_size``: (width, height) pixels; ``seed``
    draws the key frame times. Deterministic: the same arguments write the same files."""
    root = Path(root)
    flags = _can_bus_flags(can_bus, len(scenes))
    _check_scenes(scenes, location)
    tables = _Tables()
    categories = _add_vocabulary(tables)
    sensors = {
        channel: tables.add("sensor", _token("sensor", channel), channel=channel, modality=modality)
        for channel, modality in [(LIDAR, "lidar"), *((c, "camera") for c in CAMERAS)]
    }
    expansion = _MapExpansion()
    images = {channel: _jpeg(image_size, i) for i, channel in enumerate(CAMERAS)}
    written, x_start = [], MAP_MARGIN
    for i, ((name, source), has_can) in enumerate(zip(scenes, flags, strict=True)):
        scenario = _cut(source)
        lo, hi = _extent(scenario)
        offset = np.array([x_start, MAP_MARGIN]) - lo
        x_start += float(hi[0] - lo[0]) + MAP_MARGIN
        key_utimes = _keyframe_utimes(
            np.random.default_rng([seed, i]), scenario, FIRST_UTIME + i * SCENE_SPACING_US
        )
        if has_can:
            status = can_signals(scenario.ego, scenario.dt)[:, [0, 2, 4]]  # speed, acceleration, yaw rate
            scenario = dataclasses.replace(scenario, ego=dataclasses.replace(scenario.ego, status=status))
            _write_can_bus(root / "can_bus", name, scenario, offset, key_utimes)
        scene = _Scene(name, scenario, offset, key_utimes, location)
        scene.write(root, tables, sensors, categories, images, image_size)
        lane_tokens = expansion.add_map(name, scenario.map, offset)
        written.append(
            SyntheticScene(
                name=name,
                token=scene.token,
                location=location,
                offset=offset,
                scenario=scenario,
                keyframe_times=key_utimes * 1e-6,
                can_bus=has_can,
                lane_tokens=lane_tokens,
                instance_agent=scene.instance_agent,
            )
        )
    mask = f"maps/{hashlib.md5(location.encode()).hexdigest()}.png"
    tables.add(
        "map",
        _token("map", location),
        category="semantic_prior",
        filename=mask,
        log_tokens=[r["token"] for r in tables.rows["log"]],
    )
    _write_mask(root / mask)
    tables.write(root / version)
    expansion.write(root / "maps" / "expansion" / f"{location}.json")
    return written


# ---------------------------------------------------------------------------------------------- time


def scene_steps(utimes: np.ndarray, keyframe_utimes: np.ndarray) -> np.ndarray:
    """(M,) fractional scenario steps of the times ``utimes`` (M,) (microseconds) of a scene whose
    key frames are at ``keyframe_utimes`` (K,), K >= 2: piecewise linear, step 5k at key frame k,
    extended linearly beyond the first and last key frames."""
    t = np.asarray(keyframe_utimes, dtype=np.float64)
    u = np.asarray(utimes, dtype=np.float64)
    k = np.clip(np.searchsorted(t, u, side="right") - 1, 0, len(t) - 2)
    return STEPS_PER_KEYFRAME * (k + (u - t[k]) / (t[k + 1] - t[k]))


def _keyframe_utimes(rng: np.random.Generator, scenario: Scenario, t0: int) -> np.ndarray:
    """(K,) int64 microseconds: t_k = t0 + 0.5 k + U(-jitter, jitter) s."""
    k = np.arange((scenario.num_steps - 1) // STEPS_PER_KEYFRAME + 1)
    jitter = rng.uniform(-KEYFRAME_JITTER_S, KEYFRAME_JITTER_S, len(k))
    return t0 + np.round((k * KEYFRAME_DT + jitter) * 1e6).astype(np.int64)


def _between(t0: int, t1: int, periods: int) -> list[int]:
    """The periods - 1 times (microseconds) that split [t0, t1] into ``periods`` even parts."""
    return [int(t0 + round(m * (t1 - t0) / periods)) for m in range(1, periods)]


def _at_steps(values: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """values (T, ...) per scenario step, linearly interpolated at fractional ``steps`` (M,) and
    extrapolated beyond 0 .. T-1 by the end segments; exact at integer steps."""
    i = np.clip(np.floor(steps).astype(np.int64), 0, len(values) - 2)
    w = (steps - i).reshape(-1, *([1] * (values.ndim - 1)))
    return (1.0 - w) * values[i] + w * values[i + 1]


# ---------------------------------------------------------------------------------------------- ego


def rear_axle(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(..., 2) rear-axle positions of box centres ``xy`` (..., 2) heading ``yaw`` (...,)."""
    return xy - REAR_AXLE_TO_CENTRE * np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


def _ego_at(ego: EgoTrack, steps: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The global rear axle (M, 2) and heading (M,) of the ego at fractional ``steps`` (M,)."""
    xy = _at_steps(ego.xy, steps)
    yaw = _at_steps(np.unwrap(ego.yaw), steps)
    return rear_axle(xy, yaw) + offset, yaw


def can_signals(ego: EgoTrack, dt: float) -> np.ndarray:
    """(T, 5) per step, the vehicle frame's (x forward, y left) motion that the CAN bus reports:
    forward speed (m/s, the velocity along the heading), lateral speed of the rear axle (m/s),
    forward acceleration (m/s^2, the speed's derivative), lateral acceleration (m/s^2, speed x
    yaw rate), yaw rate (rad/s, the unwrapped heading's derivative). Derivatives: second-order
    central differences, one-sided at the ends (``np.gradient``)."""
    heading = np.stack([np.cos(ego.yaw), np.sin(ego.yaw)], axis=-1)
    left = np.stack([-heading[:, 1], heading[:, 0]], axis=-1)
    speed = (ego.vel * heading).sum(-1)
    yaw_rate = np.gradient(np.unwrap(ego.yaw), dt)
    lateral = (ego.vel * left).sum(-1) - yaw_rate * REAR_AXLE_TO_CENTRE
    return np.stack([speed, lateral, np.gradient(speed, dt), speed * yaw_rate, yaw_rate], axis=-1)


def yaw_quaternion(yaw: float) -> list[float]:
    """[w, x, y, z] of a rotation by ``yaw`` (rad) about +z."""
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def matrix_quaternion(r: np.ndarray) -> list[float]:
    """[w, x, y, z] (w >= 0) of a rotation matrix (3, 3), from its largest component (Shepperd)."""
    if np.trace(r) > 0:
        s = 2.0 * np.sqrt(1.0 + np.trace(r))  # 4 w
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])  # 4 x
        q = [(r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])  # 4 y
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])  # 4 z
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4]
    sign = 1.0 if q[0] >= 0 else -1.0
    return [float(sign * v) for v in q]


def camera_rotation(yaw: float) -> np.ndarray:
    """(3, 3) camera frame (x right, y down, z forward along the optical axis) -> vehicle frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ CAMERA_AXES


def camera_intrinsic(image_size: tuple[int, int]) -> list[list[float]]:
    """3x3 pinhole matrix (pixels) of an image (width, height): the principal point at its centre."""
    width, height = image_size
    f = FOCAL_PER_WIDTH * width
    return [[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]]


# ---------------------------------------------------------------------------------------------- checks


def _can_bus_flags(can_bus: bool | Sequence[bool], n: int) -> list[bool]:
    flags = [bool(can_bus)] * n if isinstance(can_bus, bool) else [bool(f) for f in can_bus]
    if len(flags) != n:
        raise ValueError(f"can_bus has {len(flags)} flags for {n} scenes")
    return flags


def _check_scenes(scenes: Sequence[tuple[str, Scenario]], location: str) -> None:
    if location not in LOCATIONS:
        raise ValueError(f"unknown nuScenes location {location!r}; one of {sorted(LOCATIONS)}")
    names = [name for name, _ in scenes]
    if len(set(names)) != len(names):
        raise ValueError(f"scene names must be unique, got {names}")
    for name, scenario in scenes:
        if not SCENE_NAME.match(name):
            raise ValueError(f"scene name {name!r} is not of the form scene-0123")
        if not np.isclose(scenario.dt, SIM_DT):
            raise ValueError(f"{name}: the scenario's dt is {scenario.dt} s, not {SIM_DT} s")
        if scenario.num_steps <= STEPS_PER_KEYFRAME:
            raise ValueError(f"{name}: {scenario.num_steps} steps make fewer than 2 key frames")


def _cut(scenario: Scenario) -> Scenario:
    """The scenario's steps 0 .. 5 (K - 1), without cameras or ego status."""
    n = (scenario.num_steps - 1) // STEPS_PER_KEYFRAME * STEPS_PER_KEYFRAME + 1
    a, e = scenario.agents, scenario.ego
    agents = dataclasses.replace(a, xy=a.xy[:, :n], yaw=a.yaw[:, :n], vel=a.vel[:, :n], valid=a.valid[:, :n])
    ego = dataclasses.replace(e, xy=e.xy[:n], yaw=e.yaw[:n], vel=e.vel[:n], status=None)
    return dataclasses.replace(scenario, agents=agents, ego=ego, cameras=None)


def _extent(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(2,), (2,) the lower and upper corner of the scenario's map, ego, agents and route (m)."""
    m = scenario.map
    parts = [*m.lanes, *m.dividers, *m.boundaries, *m.crossings, *m.drivable, scenario.ego.xy]
    parts += [scenario.agents.xy[scenario.agents.valid], scenario.route.polyline.reshape(-1, 2)]
    points = np.concatenate(parts)
    return points.min(0), points.max(0)


# ---------------------------------------------------------------------------------------------- tables


def _token(*parts: object) -> str:
    """A nuScenes-like token (32 hex digits), a hash of ``parts``."""
    return hashlib.md5("/".join(str(p) for p in parts).encode()).hexdigest()


def _link(records: list[dict]) -> list[dict]:
    """Set ``prev`` / ``next`` of a chain of records in order."""
    for i, r in enumerate(records):
        r["prev"] = records[i - 1]["token"] if i else ""
        r["next"] = records[i + 1]["token"] if i + 1 < len(records) else ""
    return records


class _Tables:
    """The 13 tables' records."""

    def __init__(self) -> None:
        self.rows: dict[str, list[dict]] = {name: [] for name in TABLES}

    def add(self, table: str, token: str, **fields: object) -> str:
        self.rows[table].append({"token": token, **fields})
        return token

    def write(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        for name, rows in self.rows.items():
            (folder / f"{name}.json").write_text(json.dumps(rows))


def _add_vocabulary(tables: _Tables) -> dict[int, str]:
    """The category, attribute and visibility tables; agent class -> category token."""
    for name, description in CATEGORY_DESCRIPTIONS.items():
        tables.add("category", _token("category", name), name=name, description=description)
    for name in ATTRIBUTES:
        tables.add("attribute", _token("attribute", name), name=name, description=name)
    for token, level in VISIBILITIES:
        tables.add("visibility", token, level=level, description=f"visibility of whole object is {level}")
    return {cls: _token("category", name) for cls, name in CATEGORIES.items()}


def _jpeg(image_size: tuple[int, int], index: int) -> bytes:
    """A tiny solid-colour JPEG of ``image_size`` (width, height)."""
    buffer = io.BytesIO()
    Image.new("RGB", image_size, (40 * index % 256, 96, 160)).save(buffer, format="JPEG")
    return buffer.getvalue()


def _write_mask(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.zeros((10, 10), dtype=np.uint8)).save(path)


class _Scene:
    """One scene's records: log, calibrated sensors, samples, sample data with their ego poses,
    annotations and instances."""

    def __init__(
        self, name: str, scenario: Scenario, offset: np.ndarray, key_utimes: np.ndarray, location: str
    ):
        self.name, self.scenario, self.offset, self.key_utimes = name, scenario, offset, key_utimes
        self.location = location
        self.token = _token(name, "scene")
        self.sample_tokens = [_token(name, "sample", k) for k in range(len(key_utimes))]
        self.instance_agent: dict[str, int] = {}
        tz = timezone(timedelta(hours=LOCATIONS[location]))
        start = datetime.fromtimestamp(int(key_utimes[0]) * 1e-6, tz)
        self.logfile = f"{VEHICLE_NAME}-{start:%Y-%m-%d-%H-%M-%S}{start:%z}"
        self.date = f"{start:%Y-%m-%d}"

    def write(
        self,
        root: Path,
        tables: _Tables,
        sensors: dict[str, str],
        categories: dict[int, str],
        images: dict[str, bytes],
        image_size: tuple[int, int],
    ) -> None:
        log = tables.add(
            "log",
            _token(self.name, "log"),
            logfile=self.logfile,
            vehicle=VEHICLE_NAME,
            date_captured=self.date,
            location=self.location,
        )
        samples = [
            {"token": t, "timestamp": int(u), "scene_token": self.token}
            for t, u in zip(self.sample_tokens, self.key_utimes, strict=True)
        ]
        tables.rows["sample"] += _link(samples)
        self._lidar(tables, self._calibrate(tables, LIDAR, sensors[LIDAR], image_size))
        for channel, image in images.items():
            calibration = self._calibrate(tables, channel, sensors[channel], image_size)
            self._camera(root, tables, channel, calibration, image, image_size)
        self._annotations(tables, categories)
        description = f"Synthetic scene from {self.scenario.scenario_id}"
        tables.add(
            "scene",
            self.token,
            name=self.name,
            description=description,
            log_token=log,
            nbr_samples=len(samples),
            first_sample_token=self.sample_tokens[0],
            last_sample_token=self.sample_tokens[-1],
        )

    def _calibrate(self, tables: _Tables, channel: str, sensor: str, image_size: tuple[int, int]) -> str:
        token = _token(self.name, "calibrated_sensor", channel)
        if channel == LIDAR:
            return tables.add(
                "calibrated_sensor",
                token,
                sensor_token=sensor,
                translation=list(LIDAR_TRANSLATION),
                rotation=yaw_quaternion(LIDAR_YAW),
                camera_intrinsic=[],
            )
        mount = MOUNTS[channel]
        return tables.add(
            "calibrated_sensor",
            token,
            sensor_token=sensor,
            translation=list(mount.translation),
            rotation=matrix_quaternion(camera_rotation(mount.yaw)),
            camera_intrinsic=camera_intrinsic(image_size),
        )

    def _sample_data(
        self,
        tables: _Tables,
        channel: str,
        frames: list[tuple[int, int, bool]],
        fields: Callable[[str, int, bool], dict],
    ) -> None:
        """A channel's chain of sample data, frames (timestamp, sample index, is key frame) in time
        order, each with its ego pose (same token)."""
        utimes = np.array([u for u, _, _ in frames], dtype=np.int64)
        xy, yaw = _ego_at(self.scenario.ego, scene_steps(utimes, self.key_utimes), self.offset)
        records = []
        for (utime, k, key), p, h in zip(frames, xy, yaw, strict=True):
            token = _token(self.name, channel, utime)
            tables.add(
                "ego_pose",
                token,
                timestamp=utime,
                rotation=yaw_quaternion(float(wrap_angle(h))),
                translation=[float(p[0]), float(p[1]), 0.0],
            )
            records.append(
                {
                    "token": token,
                    "sample_token": self.sample_tokens[k],
                    "ego_pose_token": token,
                    "timestamp": utime,
                    "is_key_frame": key,
                    **fields(channel, utime, key),
                }
            )
        tables.rows["sample_data"] += _link(records)

    def _lidar(self, tables: _Tables, calibration: str) -> None:
        frames = []
        for k, (t0, t1) in enumerate(zip(self.key_utimes[:-1], self.key_utimes[1:], strict=True)):
            frames.append((int(t0), k, True))
            frames += [(u, k + 1, False) for u in _between(int(t0), int(t1), LIDAR_PERIODS_PER_KEYFRAME)]
        frames.append((int(self.key_utimes[-1]), len(self.key_utimes) - 1, True))

        def fields(channel: str, utime: int, key: bool) -> dict:
            folder = "samples" if key else "sweeps"
            return {
                "calibrated_sensor_token": calibration,
                "fileformat": "pcd",
                "height": 0,
                "width": 0,
                "filename": f"{folder}/{channel}/{self.logfile}__{channel}__{utime}.pcd.bin",
            }

        self._sample_data(tables, LIDAR, frames, fields)

    def _camera(
        self,
        root: Path,
        tables: _Tables,
        channel: str,
        calibration: str,
        image: bytes,
        image_size: tuple[int, int],
    ) -> None:
        delay = MOUNTS[channel].delay_us
        frames = [(int(u) + delay, k, True) for k, u in enumerate(self.key_utimes)]
        (root / "samples" / channel).mkdir(parents=True, exist_ok=True)

        def fields(channel: str, utime: int, key: bool) -> dict:
            filename = f"samples/{channel}/{self.logfile}__{channel}__{utime}.jpg"
            (root / filename).write_bytes(image)
            return {
                "calibrated_sensor_token": calibration,
                "fileformat": "jpg",
                "width": image_size[0],
                "height": image_size[1],
                "filename": filename,
            }

        self._sample_data(tables, channel, frames, fields)

    def _annotations(self, tables: _Tables, categories: dict[int, str]) -> None:
        """Annotations of the agents near the ego at the key frames, one instance per run."""
        agents, ego = self.scenario.agents, self.scenario.ego
        steps = np.arange(len(self.key_utimes)) * STEPS_PER_KEYFRAME
        distance = np.linalg.norm(agents.xy[:, steps] - ego.xy[None, steps], axis=-1)  # (A, K)
        seen = agents.valid[:, steps] & (distance <= ANNOTATION_RADIUS)
        valid = agents.valid  # (A, T)
        bridged = (
            valid[:, : steps[-1]].reshape(len(valid), -1, STEPS_PER_KEYFRAME).all(-1) & valid[:, steps[1:]]
        )
        for a in range(agents.num_agents):
            cls = int(agents.cls[a])
            size = [float(agents.width[a]), float(agents.length[a]), HEIGHTS[cls]]
            for k0, k1 in _runs(seen[a], bridged[a]):
                instance = _token(self.name, "instance", a, k0)
                records = []
                for k in range(k0, k1):
                    x, y = agents.xy[a, steps[k]] + self.offset
                    records.append(
                        {
                            "token": _token(self.name, "sample_annotation", a, k),
                            "sample_token": self.sample_tokens[k],
                            "instance_token": instance,
                            "visibility_token": ANNOTATION_VISIBILITY,
                            "attribute_tokens": [],
                            "translation": [float(x), float(y), size[2] / 2],
                            "size": size,
                            "rotation": yaw_quaternion(float(agents.yaw[a, steps[k]])),
                            "num_lidar_pts": max(1, int(LIDAR_POINTS_AT_1M / (1.0 + distance[a, k]))),
                            "num_radar_pts": 0,
                        }
                    )
                tables.rows["sample_annotation"] += _link(records)
                tables.add(
                    "instance",
                    instance,
                    category_token=categories[cls],
                    nbr_annotations=len(records),
                    first_annotation_token=records[0]["token"],
                    last_annotation_token=records[-1]["token"],
                )
                self.instance_agent[instance] = a


def _runs(seen: np.ndarray, bridged: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) key frame ranges of the runs of ``seen`` (K,) that ``bridged`` (K - 1,) links
    (True: the agent is valid at every step from key frame k to k + 1)."""
    linked = np.concatenate([[False], seen[:-1] & seen[1:] & bridged, [False]])
    starts = np.flatnonzero(seen & ~linked[:-1])
    stops = np.flatnonzero(seen & ~linked[1:]) + 1
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


# ---------------------------------------------------------------------------------------------- CAN bus


def _write_can_bus(
    folder: Path, name: str, scenario: Scenario, offset: np.ndarray, key_utimes: np.ndarray
) -> None:
    """pose (50 Hz over the key frames' span), route and meta messages of one scene."""
    utimes = np.arange(key_utimes[0], key_utimes[-1] + 1, CAN_POSE_PERIOD_US)
    steps = scene_steps(utimes, key_utimes)
    xy, yaw = _ego_at(scenario.ego, steps, offset)
    signals = _at_steps(can_signals(scenario.ego, scenario.dt), steps)
    pose = [
        {
            "utime": int(u),
            "pos": [float(p[0]), float(p[1]), 0.0],
            "orientation": yaw_quaternion(float(wrap_angle(h))),
            "vel": [float(s[0]), float(s[1]), 0.0],
            "accel": [float(s[2]), float(s[3]), 0.0],
            "rotation_rate": [0.0, 0.0, float(s[4])],
        }
        for u, p, h, s in zip(utimes, xy, yaw, signals, strict=True)
    ]
    route = (scenario.route.polyline.reshape(-1, 2) + offset).tolist()
    meta = {
        "pose": {
            "num_messages": len(pose),
            "frequency_hz": 1e6 / CAN_POSE_PERIOD_US,
            "first_utime": pose[0]["utime"],
            "last_utime": pose[-1]["utime"],
        }
    }
    folder.mkdir(parents=True, exist_ok=True)
    for message, content in (("pose", pose), ("route", route), ("meta", meta)):
        (folder / f"{name}_{message}.json").write_text(json.dumps(content))


# ---------------------------------------------------------------------------------------------- map


def _lane_edges(line: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """The left and right edge (N, 2) of a lane's strip, +-width/2 along the vertex normals."""
    normal = unit_vectors(np.gradient(line, axis=0))[:, ::-1] * np.array([-1.0, 1.0])
    return line + normal * width / 2, line - normal * width / 2


def _arcline_path(line: np.ndarray) -> list[dict]:
    """One straight arcline path (shape LSR, zero-length arcs) per segment of a polyline (N, 2)."""
    paths = []
    for p, q in zip(line[:-1], line[1:], strict=True):
        length = float(np.hypot(*(q - p)))
        if length < 1e-6:
            continue
        yaw = float(np.arctan2(q[1] - p[1], q[0] - p[0]))
        paths.append(
            {
                "start_pose": [float(p[0]), float(p[1]), yaw],
                "end_pose": [float(q[0]), float(q[1]), yaw],
                "shape": "LSR",
                "radius": STRAIGHT_RADIUS,
                "segment_length": [0.0, length, 0.0],
            }
        )
    return paths


class _MapExpansion:
    """The layers of one map expansion file, the maps of several scenes merged."""

    def __init__(self) -> None:
        self.layers: dict[str, list[dict]] = {name: [] for name in MAP_LAYERS}
        self.arcline_path_3: dict[str, list[dict]] = {}
        self.connectivity: dict[str, dict[str, list[str]]] = {}
        self._count = 0

    def _new(self, prefix: str, kind: str) -> str:
        self._count += 1
        return _token(prefix, kind, self._count)

    def nodes(self, prefix: str, points: np.ndarray) -> list[str]:
        tokens = [self._new(prefix, "node") for _ in points]
        self.layers["node"] += [
            {"token": t, "x": float(x), "y": float(y)} for t, (x, y) in zip(tokens, points, strict=True)
        ]
        return tokens

    def line(self, prefix: str, nodes: list[str]) -> str:
        token = self._new(prefix, "line")
        self.layers["line"].append({"token": token, "node_tokens": nodes})
        return token

    def polygon(self, prefix: str, nodes: list[str]) -> str:
        token = self._new(prefix, "polygon")
        self.layers["polygon"].append({"token": token, "exterior_node_tokens": nodes, "holes": []})
        return token

    def add_map(self, prefix: str, m: MapData, offset: np.ndarray) -> list[str]:
        """Add a scene's map translated by ``offset``; the lane tokens (L,)."""
        lanes = [line + offset for line in m.lanes]
        tokens = [_token(prefix, "lane", i) for i in range(m.num_lanes)]
        predecessors = m.lane_predecessors()
        strips = []
        for i, line in enumerate(lanes):
            left, right = _lane_edges(line, float(m.lane_width[i]))
            strips.append(np.concatenate([left, right]))
            left_nodes, right_nodes = self.nodes(prefix, left), self.nodes(prefix, right)
            polygon = self.polygon(prefix, left_nodes + right_nodes[::-1])
            if m.lane_is_connector[i]:
                self.layers["lane_connector"].append({"token": tokens[i], "polygon_token": polygon})
            else:
                self.layers["lane"].append(
                    {
                        "token": tokens[i],
                        "polygon_token": polygon,
                        "lane_type": "CAR",
                        "from_edge_line_token": self.line(prefix, [left_nodes[0], right_nodes[0]]),
                        "to_edge_line_token": self.line(prefix, [left_nodes[-1], right_nodes[-1]]),
                        "left_lane_divider_segments": _divider_segments(left_nodes, m.lane_left[i] >= 0),
                        "right_lane_divider_segments": _divider_segments(right_nodes, m.lane_right[i] >= 0),
                    }
                )
            self.arcline_path_3[tokens[i]] = _arcline_path(line)
            self.connectivity[tokens[i]] = {
                "incoming": [tokens[j] for j in predecessors[i]],
                "outgoing": [tokens[j] for j in m.lane_successors[i]],
            }
        for divider, solid in zip(m.dividers, m.divider_solid, strict=True):
            nodes = self.nodes(prefix, divider + offset)
            record = {"token": self._new(prefix, "divider"), "line_token": self.line(prefix, nodes)}
            if solid:
                self.layers["road_divider"].append(record)
            else:
                self.layers["lane_divider"].append(
                    {**record, "lane_divider_segments": _divider_segments(nodes, True)}
                )
        for crossing in m.crossings:
            polygon = self.polygon(prefix, self.nodes(prefix, crossing + offset))
            self.layers["ped_crossing"].append(
                {"token": self._new(prefix, "ped_crossing"), "polygon_token": polygon}
            )
        drivable = [p + offset for p in m.drivable]
        areas = []
        for p in drivable:
            areas.append(self._new(prefix, "drivable_area"))
            self.layers["drivable_area"].append(
                {"token": areas[-1], "polygon_tokens": [self.polygon(prefix, self.nodes(prefix, p))]}
            )
        self._road_segments(prefix, m, lanes, strips, drivable, areas)
        return tokens

    def _road_segments(
        self,
        prefix: str,
        m: MapData,
        lanes: list[np.ndarray],
        strips: list[np.ndarray],
        drivable: list[np.ndarray],
        areas: list[str],
    ) -> None:
        """One road segment per road id: the convex hull of its lanes' strips, an intersection where
        it holds a connector, in the drivable area that contains most of its centerline points."""
        shapes = [PolygonPath(p) for p in drivable]
        for road in np.unique(m.lane_road):
            members = np.flatnonzero(m.lane_road == road)
            points = np.concatenate([strips[i] for i in members])
            hull = points[ConvexHull(points).vertices]
            centre = np.concatenate([lanes[i] for i in members])
            inside = [int(s.contains_points(centre).sum()) for s in shapes]
            area = areas[int(np.argmax(inside))] if inside and max(inside) > 0 else ""
            self.layers["road_segment"].append(
                {
                    "token": self._new(prefix, "road_segment"),
                    "polygon_token": self.polygon(prefix, self.nodes(prefix, hull)),
                    "is_intersection": bool(m.lane_is_connector[members].any()),
                    "drivable_area_token": area,
                }
            )

    def write(self, path: Path) -> None:
        xy = np.array([[n["x"], n["y"]] for n in self.layers["node"]]).reshape(-1, 2)
        canvas = (xy.max(0) if len(xy) else np.zeros(2)) + MAP_MARGIN
        content = {
            "version": MAP_VERSION,
            "canvas_edge": [float(canvas[0]), float(canvas[1])],
            **self.layers,
            "arcline_path_3": self.arcline_path_3,
            "connectivity": self.connectivity,
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(content))


def _divider_segments(nodes: list[str], dashed: bool) -> list[dict]:
    """Divider segments along ``nodes``: dashed white between same-direction lanes, else none painted."""
    kind = "SINGLE_DASHED_WHITE" if dashed else "NIL"
    return [{"node_token": n, "segment_type": kind} for n in nodes]
