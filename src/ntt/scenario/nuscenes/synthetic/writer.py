"""Writing a synthetic nuScenes data root: the scenes side by side, their tables, images, mask,
map expansion and CAN bus files (layout and conventions: the package docstring)."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from ntt.frames import SIM_DT, STEPS_PER_KEYFRAME
from ntt.scenario.nuscenes.cameras import CAMERAS
from ntt.scenario.nuscenes.synthetic.can_bus import write_can_bus
from ntt.scenario.nuscenes.synthetic.map_expansion import MAP_MARGIN, MapExpansion
from ntt.scenario.nuscenes.synthetic.poses import can_signals, draw_keyframe_utimes
from ntt.scenario.nuscenes.synthetic.scene import LOCATIONS, SceneRecords
from ntt.scenario.nuscenes.synthetic.tables import Tables, add_vocabulary, make_token
from ntt.scenario.nuscenes.tracks import LIDAR
from ntt.scenario.schema import Scenario

SCENE_NAME = re.compile(r"^scene-\d{4}$")  # the devkit's CAN bus API accepts no other names
FIRST_UTIME = 1532402927647951  # microseconds: about the first key frame of the first scene (2018-07-24)
SCENE_SPACING_US = 3_600_000_000  # one log per scene, an hour apart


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
    """Write ``scenes`` as a nuScenes data root under ``root`` (see the package docstring).
    ``can_bus``: for every scene or per scene; ``image_size``: (width, height) pixels; ``seed``
    draws the key frame times. Deterministic: the same arguments write the same files."""
    root = Path(root)
    flags = _can_bus_flags(can_bus, len(scenes))
    _check_scenes(scenes, location)
    tables = Tables()
    categories = add_vocabulary(tables)
    sensors = {
        channel: tables.add("sensor", make_token("sensor", channel), channel=channel, modality=modality)
        for channel, modality in [(LIDAR, "lidar"), *((c, "camera") for c in CAMERAS)]
    }
    expansion = MapExpansion()
    images = {channel: _jpeg(image_size, i) for i, channel in enumerate(CAMERAS)}
    written, x_start = [], MAP_MARGIN
    for i, ((name, source), has_can) in enumerate(zip(scenes, flags, strict=True)):
        scenario = _cut(source)
        lo, hi = _extent(scenario)
        offset = np.array([x_start, MAP_MARGIN]) - lo
        x_start += float(hi[0] - lo[0]) + MAP_MARGIN
        key_utimes = draw_keyframe_utimes(
            np.random.default_rng([seed, i]), scenario, FIRST_UTIME + i * SCENE_SPACING_US
        )
        if has_can:
            status = can_signals(scenario.ego, scenario.dt)[:, [0, 2, 4]]  # speed, acceleration, yaw rate
            scenario = dataclasses.replace(scenario, ego=dataclasses.replace(scenario.ego, status=status))
            write_can_bus(root / "can_bus", name, scenario, offset, key_utimes)
        scene = SceneRecords(name, scenario, offset, key_utimes, location)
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
        make_token("map", location),
        category="semantic_prior",
        filename=mask,
        log_tokens=[r["token"] for r in tables.rows["log"]],
    )
    _write_mask(root / mask)
    tables.write(root / version)
    expansion.write(root / "maps" / "expansion" / f"{location}.json")
    return written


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


def _jpeg(image_size: tuple[int, int], index: int) -> bytes:
    """A tiny solid-colour JPEG of ``image_size`` (width, height)."""
    buffer = io.BytesIO()
    Image.new("RGB", image_size, (40 * index % 256, 96, 160)).save(buffer, format="JPEG")
    return buffer.getvalue()


def _write_mask(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.zeros((10, 10), dtype=np.uint8)).save(path)
