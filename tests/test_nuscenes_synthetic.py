"""The synthetic nuScenes data root, read back through nuscenes-devkit's own classes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("nuscenes", reason="nuscenes-devkit not installed: pip install -e '.[nuscenes]'")

from nuscenes.can_bus.can_bus_api import NuScenesCanBus  # noqa: E402
from nuscenes.map_expansion.arcline_path_utils import discretize_lane  # noqa: E402
from nuscenes.map_expansion.map_api import NuScenesMap  # noqa: E402
from nuscenes.nuscenes import NuScenes  # noqa: E402
from PIL import Image  # noqa: E402
from pyquaternion import Quaternion  # noqa: E402

from ntt.frames import wrap_angle  # noqa: E402
from ntt.geometry import point_to_polyline  # noqa: E402
from ntt.scenario.nuscenes.synthetic import (  # noqa: E402
    CAMERAS,
    REAR_AXLE_TO_CENTRE,
    SyntheticScene,
    can_signals,
    matrix_quaternion,
    procedural_scenarios,
    write_nuscenes_root,
)
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE  # noqa: E402

VERSION, LOCATION = "v1.0-mini", "singapore-onenorth"
DURATION_S = 10.0  # T = 101 steps -> K = 21 key frames
K = 21
CHANNELS = {
    "LIDAR_TOP",
    "CAM_FRONT",
    "CAM_FRONT_RIGHT",
    "CAM_FRONT_LEFT",
    "CAM_BACK",
    "CAM_BACK_LEFT",
    "CAM_BACK_RIGHT",
}
CAMERA_YAW_DEG = {"CAM_FRONT": 0, "CAM_FRONT_RIGHT": -55, "CAM_FRONT_LEFT": 55, "CAM_BACK": 180,
                  "CAM_BACK_LEFT": 110, "CAM_BACK_RIGHT": -110}  # fmt: skip
CATEGORY = {VEHICLE: "vehicle.car", PEDESTRIAN: "human.pedestrian.adult", CYCLIST: "vehicle.bicycle",
            OBSTACLE: "movable_object.barrier"}  # fmt: skip
GAP_KEY = 3  # the key frame around which two agents of scene 0 go missing (see ``sources``)


def _near_run(s, lo: int, hi: int, exclude: tuple[int, ...] = ()) -> int:
    """An agent of scenario ``s`` valid and within 60 m of the ego at every key frame lo .. hi."""
    steps = np.arange(lo, hi + 1) * 5
    near = np.linalg.norm(s.agents.xy[:, steps] - s.ego.xy[None, steps], axis=-1) < 55.0
    ok = (s.agents.valid[:, lo * 5 : hi * 5 + 1].all(1)) & near.all(1)
    ok[list(exclude)] = False
    return int(np.flatnonzero(ok)[0])


@pytest.fixture(scope="module")
def gapped() -> tuple[list, dict[str, int]]:
    """Two 10 s procedural scenes; in the first, agent ``between`` is missing at one step between key
    frames GAP_KEY and GAP_KEY + 1, agent ``at`` at key frame GAP_KEY itself."""
    (n0, s0), (n1, s1) = procedural_scenarios(2, seed0=3, duration_s=DURATION_S, first_scene=61)
    between = _near_run(s0, GAP_KEY - 2, GAP_KEY + 2)
    at = _near_run(s0, GAP_KEY - 2, GAP_KEY + 2, exclude=(between,))
    valid = s0.agents.valid.copy()
    valid[between, GAP_KEY * 5 + 2] = False
    valid[at, GAP_KEY * 5] = False
    s0 = dataclasses.replace(s0, agents=dataclasses.replace(s0.agents, valid=valid))
    return [(n0, s0), (n1, s1)], {"between": between, "at": at}


@pytest.fixture(scope="module")
def sources(gapped) -> list:
    return gapped[0]


@pytest.fixture(scope="module")
def gap_agents(gapped) -> dict[str, int]:
    return gapped[1]


@pytest.fixture(scope="module")
def written(tmp_path_factory, sources) -> tuple[Path, list[SyntheticScene]]:
    root = tmp_path_factory.mktemp("nuscenes")
    return root, write_nuscenes_root(root, sources, VERSION, location=LOCATION, can_bus=[True, False])


@pytest.fixture(scope="module")
def nusc(written) -> NuScenes:
    return NuScenes(VERSION, str(written[0]), verbose=False)


@pytest.fixture(scope="module")
def nmap(written) -> NuScenesMap:
    return NuScenesMap(str(written[0]), map_name=LOCATION)


def _samples(nusc: NuScenes, scene: SyntheticScene) -> list[dict]:
    record = nusc.get("scene", scene.token)
    out, token = [], record["first_sample_token"]
    while token:
        out.append(nusc.get("sample", token))
        token = out[-1]["next"]
    return out


def _key_index(nusc: NuScenes, scene: SyntheticScene) -> dict[str, int]:
    return {s["token"]: k for k, s in enumerate(_samples(nusc, scene))}


def _step_utimes(scene: SyntheticScene) -> np.ndarray:
    """(5 (K - 1) + 1,) the scenario steps' times (microseconds), by the rule of the module docstring."""
    t = np.round(scene.keyframe_times * 1e6)
    inner = t[:-1, None] + np.arange(5)[None] / 5 * np.diff(t)[:, None]
    return np.concatenate([inner.ravel(), t[-1:]])


def _rear_axle(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    return xy - REAR_AXLE_TO_CENTRE * np.stack([np.cos(yaw), np.sin(yaw)], -1)


def test_rear_axle_offset_is_the_zoe_geometry():
    assert pytest.approx(4.084 / 2 - 0.657) == REAR_AXLE_TO_CENTRE


def test_tables_load_with_one_sample_per_key_frame(nusc, written, sources):
    _, scenes = written
    assert len(nusc.scene) == 2 and len(nusc.sample) == 2 * K
    for scene, (name, source) in zip(scenes, sources, strict=True):
        assert scene.name == name and source.num_steps == 101
        assert scene.scenario.num_steps == 5 * (K - 1) + 1
        samples = _samples(nusc, scene)
        record = nusc.get("scene", scene.token)
        assert (
            len(samples) == record["nbr_samples"] == K and record["last_sample_token"] == samples[-1]["token"]
        )
        assert nusc.get("log", record["log_token"])["location"] == LOCATION
        stamps = np.array([s["timestamp"] for s in samples])
        np.testing.assert_array_equal(stamps, np.round(scene.keyframe_times * 1e6))
        assert np.all(np.abs(np.diff(stamps) - 500_000) <= 20_000)  # 0.5 s +- 2 x 0.01 s
        assert all(set(s["data"]) == CHANNELS for s in samples)


def test_lidar_sweeps_belong_to_the_next_sample(nusc, written):
    for scene in written[1]:
        samples = _samples(nusc, scene)
        sd = nusc.get("sample_data", samples[0]["data"]["LIDAR_TOP"])
        chain = [sd]
        while chain[-1]["next"]:
            chain.append(nusc.get("sample_data", chain[-1]["next"]))
        assert len(chain) == 10 * (K - 1) + 1  # 20 Hz
        assert np.all(np.diff([r["timestamp"] for r in chain]) > 0)
        for i, r in enumerate(chain):
            sample = nusc.get("sample", r["sample_token"])
            if i % 10 == 0:
                assert (
                    r["is_key_frame"]
                    and r["timestamp"] == sample["timestamp"]
                    and r["filename"].startswith("samples/")
                )
            else:
                before = nusc.get("sample", sample["prev"])
                assert not r["is_key_frame"] and r["filename"].startswith("sweeps/")
                assert before["timestamp"] < r["timestamp"] < sample["timestamp"]
        sweep = chain[15]  # interpolated boxes of the sample after it
        assert len(nusc.get_boxes(sweep["token"])) == len(nusc.get("sample", sweep["sample_token"])["anns"])


def test_key_frame_ego_pose_is_the_rear_axle(nusc, written):
    for scene in written[1]:
        ego = scene.scenario.ego
        for k, sample in enumerate(_samples(nusc, scene)):
            pose = nusc.get(
                "ego_pose", nusc.get("sample_data", sample["data"]["LIDAR_TOP"])["ego_pose_token"]
            )
            expected = _rear_axle(ego.xy[5 * k], ego.yaw[5 * k]) + scene.offset
            np.testing.assert_allclose(pose["translation"], [*expected, 0.0], rtol=0, atol=1e-9)
            yaw = Quaternion(pose["rotation"]).yaw_pitch_roll[0]
            assert wrap_angle(yaw - ego.yaw[5 * k]) == pytest.approx(0.0, abs=1e-9)


def test_sweep_ego_pose_interpolates_the_track(nusc, written):
    scene = written[1][0]
    ego = scene.scenario.ego
    sd = nusc.get("sample_data", _samples(nusc, scene)[4]["data"]["LIDAR_TOP"])
    for _ in range(5):  # the sweep half way to key frame 5: step 22.5
        sd = nusc.get("sample_data", sd["next"])
    pose = nusc.get("ego_pose", sd["ego_pose_token"])
    yaw = np.unwrap(ego.yaw[22:24]).mean()
    expected = _rear_axle(ego.xy[22:24].mean(0), yaw) + scene.offset
    np.testing.assert_allclose(pose["translation"][:2], expected, atol=1e-3)
    assert wrap_angle(Quaternion(pose["rotation"]).yaw_pitch_roll[0] - yaw) == pytest.approx(0.0, abs=1e-4)


def test_sensors_are_placed_as_in_nuscenes(nusc, written):
    root, scenes = written
    sample = _samples(nusc, scenes[0])[3]
    lidar = nusc.get("sample_data", sample["data"]["LIDAR_TOP"])
    cs = nusc.get("calibrated_sensor", lidar["calibrated_sensor_token"])
    np.testing.assert_allclose(cs["translation"], [0.943713, 0.0, 1.84023])
    np.testing.assert_allclose(Quaternion(cs["rotation"]).rotation_matrix @ [0, 1, 0], [1, 0, 0], atol=1e-12)
    for channel, deg in CAMERA_YAW_DEG.items():
        sd = nusc.get("sample_data", sample["data"][channel])
        cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
        r, yaw = Quaternion(cs["rotation"]).rotation_matrix, np.deg2rad(deg)
        np.testing.assert_allclose(r @ [0, 0, 1], [np.cos(yaw), np.sin(yaw), 0], atol=1e-12)  # optical axis
        np.testing.assert_allclose(r @ [1, 0, 0], [np.sin(yaw), -np.cos(yaw), 0], atol=1e-12)  # image right
        np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, -1], atol=1e-12)  # image down
        k = np.array(cs["camera_intrinsic"])
        np.testing.assert_allclose(k[:2, 2], [8.0, 4.5])  # the image centre of 16 x 9 pixels
        np.testing.assert_allclose(k[2], [0, 0, 1])
        assert (
            0 < abs(sd["timestamp"] - sample["timestamp"]) <= 15_000 and sd["ego_pose_token"] == sd["token"]
        )
        assert sd["fileformat"] == "jpg" and (sd["width"], sd["height"]) == (16, 9)
        with Image.open(root / sd["filename"]) as im:
            assert im.size == (16, 9) and im.format == "JPEG"


def test_matrix_quaternion_matches_pyquaternion():
    rng = np.random.default_rng(0)
    rotations = [Quaternion(q / np.linalg.norm(q)).rotation_matrix for q in rng.normal(size=(20, 4))]
    rotations += [
        np.diag([1.0, -1.0, -1.0]),
        np.diag([-1.0, 1.0, -1.0]),
        np.diag([-1.0, -1.0, 1.0]),
    ]  # 180 deg
    for r in rotations:
        np.testing.assert_allclose(Quaternion(matrix_quaternion(r)).rotation_matrix, r, atol=1e-12)
        assert matrix_quaternion(r)[0] >= 0


def test_annotations_are_the_agents_at_the_key_frames(nusc, written):
    for scene in written[1]:
        agents, key = scene.scenario.agents, _key_index(nusc, scene)
        for ann in (nusc.get("sample_annotation", t) for s in _samples(nusc, scene) for t in s["anns"]):
            a, k = scene.instance_agent[ann["instance_token"]], key[ann["sample_token"]]
            np.testing.assert_allclose(ann["translation"][:2], agents.xy[a, 5 * k] + scene.offset, atol=1e-9)
            np.testing.assert_allclose(ann["size"][:2], [agents.width[a], agents.length[a]])  # w, l, h
            box = nusc.get_box(ann["token"])
            np.testing.assert_allclose(box.wlh[:2], [agents.width[a], agents.length[a]])
            assert box.center[2] == pytest.approx(box.wlh[2] / 2)
            assert wrap_angle(box.orientation.yaw_pitch_roll[0] - agents.yaw[a, 5 * k]) == pytest.approx(
                0, abs=1e-9
            )
            assert ann["category_name"] == CATEGORY[int(agents.cls[a])] and ann["num_lidar_pts"] >= 1


def test_every_agent_near_the_ego_is_annotated_once(nusc, written):
    for scene in written[1]:
        s = scene.scenario
        for k, sample in enumerate(_samples(nusc, scene)):
            d = np.linalg.norm(s.agents.xy[:, 5 * k] - s.ego.xy[5 * k], axis=-1)
            expected = np.flatnonzero(s.agents.valid[:, 5 * k] & (d <= 60.0))
            got = sorted(
                scene.instance_agent[nusc.get("sample_annotation", t)["instance_token"]]
                for t in sample["anns"]
            )
            assert got == expected.tolist()


def test_instances_are_contiguous_chains(nusc, written):
    for scene in written[1]:
        for instance in (nusc.get("instance", t) for t in scene.instance_agent):
            chain = [nusc.get("sample_annotation", instance["first_annotation_token"])]
            while chain[-1]["next"]:
                chain.append(nusc.get("sample_annotation", chain[-1]["next"]))
            assert (
                len(chain) == instance["nbr_annotations"]
                and chain[-1]["token"] == instance["last_annotation_token"]
            )
            assert chain[0]["prev"] == "" and all(a["instance_token"] == instance["token"] for a in chain)
            for a, b in zip(chain[:-1], chain[1:], strict=True):
                assert nusc.get("sample", a["sample_token"])["next"] == b["sample_token"]


def test_an_agent_that_goes_missing_comes_back_as_a_new_instance(nusc, written, gap_agents):
    scene = written[1][0]
    key = _key_index(nusc, scene)

    def runs(agent: int) -> list[list[int]]:
        out = []
        for token in (t for t, a in scene.instance_agent.items() if a == agent):
            ann = nusc.get("sample_annotation", nusc.get("instance", token)["first_annotation_token"])
            out.append([key[ann["sample_token"]]])
            while ann["next"]:
                ann = nusc.get("sample_annotation", ann["next"])
                out[-1].append(key[ann["sample_token"]])
        return sorted(out)

    between, at = runs(gap_agents["between"]), runs(gap_agents["at"])
    assert len(between) == 2 and between[0][-1] == GAP_KEY and between[1][0] == GAP_KEY + 1
    assert len(at) == 2 and at[0][-1] == GAP_KEY - 1 and at[1][0] == GAP_KEY + 1


def test_box_velocity_is_the_agents_velocity(nusc, written):
    errors = []
    for scene in written[1]:
        agents, key, t = scene.scenario.agents, _key_index(nusc, scene), scene.keyframe_times
        for ann in nusc.sample_annotation:
            if ann["sample_token"] not in key:
                continue
            a, k = scene.instance_agent[ann["instance_token"]], key[ann["sample_token"]]
            v = nusc.box_velocity(ann["token"])[:2]
            if not (ann["prev"] and ann["next"]):
                continue
            centred = (agents.xy[a, 5 * (k + 1)] - agents.xy[a, 5 * (k - 1)]) / (t[k + 1] - t[k - 1])
            np.testing.assert_allclose(v, centred, atol=1e-6)
            errors.append(np.linalg.norm(v - agents.vel[a, 5 * k]))
    assert len(errors) > 100
    assert np.median(errors) < 0.05 and np.percentile(errors, 90) < 0.3  # m/s: turns and stops over +-0.5 s


def test_lanes_discretize_to_the_centerlines(nmap, written):
    for scene in written[1]:
        m = scene.scenario.map
        lanes, connectors = {r["token"] for r in nmap.lane}, {r["token"] for r in nmap.lane_connector}
        for i, token in enumerate(scene.lane_tokens):
            assert token in (connectors if m.lane_is_connector[i] else lanes)
            line = m.lanes[i] + scene.offset
            poses = np.array(discretize_lane(nmap.get_arcline_path(token), 0.5))
            assert max(point_to_polyline(p, line)[0] for p in poses[:, :2]) < 1e-3
            assert max(np.linalg.norm(poses[:, :2] - p, axis=1).min() for p in line) < 1e-3
            np.testing.assert_allclose(poses[[0, -1], :2], line[[0, -1]], atol=1e-3)


def test_connectivity_is_the_lane_graph(nmap, written):
    for scene in written[1]:
        m, tokens = scene.scenario.map, scene.lane_tokens
        predecessors = m.lane_predecessors()
        for i, token in enumerate(tokens):
            assert nmap.get_outgoing_lane_ids(token) == [tokens[j] for j in m.lane_successors[i]]
            assert nmap.get_incoming_lane_ids(token) == [tokens[j] for j in predecessors[i]]


def test_lane_polygons_are_the_width_strips(nmap, written):
    scene = written[1][0]
    m = scene.scenario.map
    for i in range(0, m.num_lanes, 7):
        layer = "lane_connector" if m.lane_is_connector[i] else "lane"
        polygon = nmap.extract_polygon(nmap.get(layer, scene.lane_tokens[i])["polygon_token"])
        length = np.linalg.norm(np.diff(m.lanes[i], axis=0), axis=1).sum()
        assert polygon.area == pytest.approx(length * m.lane_width[i], rel=0.1)


def test_records_in_a_patch(nmap, written):
    s0, s1 = written[1]
    x, y = s0.scenario.ego.xy[0] + s0.offset
    patch = nmap.get_records_in_patch((x - 15, y - 15, x + 15, y + 15), ["lane", "lane_connector"])
    found = set(patch["lane"] + patch["lane_connector"])
    near = {
        s0.lane_tokens[i]
        for i, line in enumerate(s0.scenario.map.lanes)
        if (np.abs(line + s0.offset - [x, y]).max(1) < 15).any()
    }
    assert near and near <= found <= set(s0.lane_tokens)
    x1, y1 = s1.scenario.ego.xy[0] + s1.offset
    patch = nmap.get_records_in_patch((x1 - 15, y1 - 15, x1 + 15, y1 + 15), ["lane", "lane_connector"])
    assert patch["lane"] + patch["lane_connector"] and not set(patch["lane"]) & set(s0.lane_tokens)
    far = nmap.canvas_edge[0] + 100
    assert not any(nmap.get_records_in_patch((far, 0, far + 50, 50)).values())


def test_map_layers_count_the_procedural_elements(nmap, written):
    scenes = written[1]
    maps = [s.scenario.map for s in scenes]
    assert len(nmap.ped_crossing) == sum(len(m.crossings) for m in maps)
    assert len(nmap.road_divider) == sum(int(m.divider_solid.sum()) for m in maps)
    assert len(nmap.lane_divider) == sum(int((~m.divider_solid).sum()) for m in maps)
    assert len(nmap.drivable_area) == sum(len(m.drivable) for m in maps)
    assert len(nmap.road_segment) == sum(len(np.unique(m.lane_road)) for m in maps)
    junctions = sum(len(np.unique(m.lane_road[m.lane_is_connector])) for m in maps)
    assert sum(r["is_intersection"] for r in nmap.road_segment) == junctions
    first = maps[0].drivable[0] + scenes[0].offset
    polygon = nmap.extract_polygon(nmap.drivable_area[0]["polygon_tokens"][0])
    np.testing.assert_allclose(np.asarray(polygon.exterior.coords)[:-1], first)


def test_scenes_lie_apart_at_positive_coordinates(nmap, written):
    xy = np.array([[n["x"], n["y"]] for n in nmap.node])
    assert (xy > 0).all() and (xy < nmap.canvas_edge).all()
    spans = []
    for scene in written[1]:
        points = np.concatenate([*scene.scenario.map.lanes, *scene.scenario.map.drivable]) + scene.offset
        spans.append((points[:, 0].min(), points[:, 0].max()))
    assert spans[0][1] < spans[1][0]


def test_can_bus_pose_is_the_scenario_motion(written):
    root, (scene, _) = written
    ego, dt = scene.scenario.ego, scene.scenario.dt
    messages = NuScenesCanBus(dataroot=str(root)).get_messages(scene.name, "pose")
    utime = np.array([m["utime"] for m in messages])
    stamps = np.round(scene.keyframe_times * 1e6)
    assert utime[0] == stamps[0] and utime[-1] <= stamps[-1] < utime[-1] + 20_000
    np.testing.assert_array_equal(np.diff(utime), 20_000)  # 50 Hz
    steps = _step_utimes(scene)
    heading = np.stack([np.cos(ego.yaw), np.sin(ego.yaw)], -1)
    speed = (ego.vel * heading).sum(-1)
    vel = np.array([m["vel"] for m in messages])
    np.testing.assert_allclose(vel[:, 0], np.interp(utime, steps, speed), atol=1e-6)
    yaw_rate = np.gradient(np.unwrap(ego.yaw), dt)
    rate = np.array([m["rotation_rate"] for m in messages])
    np.testing.assert_allclose(rate[:, 2], np.interp(utime, steps, yaw_rate), atol=1e-6)
    accel = np.array([m["accel"] for m in messages])
    np.testing.assert_allclose(accel[:, 0], np.interp(utime, steps, np.gradient(speed, dt)), atol=1e-6)
    pos = np.array([m["pos"] for m in messages])
    rear = _rear_axle(ego.xy, np.unwrap(ego.yaw)) + scene.offset
    np.testing.assert_allclose(
        pos[:, 0], np.interp(utime, steps, rear[:, 0]), atol=0.02
    )  # heading interpolated
    travelled = np.linalg.norm(np.diff(ego.xy, axis=0), axis=1).sum()
    integral = ((vel[1:, 0] + vel[:-1, 0]) / 2 * np.diff(utime) * 1e-6).sum()
    assert integral == pytest.approx(travelled, rel=0.03)
    np.testing.assert_allclose(ego.status, can_signals(ego, dt)[:, [0, 2, 4]])
    np.testing.assert_allclose(ego.status[:, 0], speed)


def test_can_bus_route_and_meta(written):
    root, (scene, _) = written
    can = NuScenesCanBus(dataroot=str(root))
    route = np.array(can.get_messages(scene.name, "route"))
    np.testing.assert_allclose(route, scene.scenario.route.polyline + scene.offset)
    assert can.get_messages(scene.name, "meta")["pose"]["num_messages"] == len(
        can.get_messages(scene.name, "pose")
    )


def test_scene_without_can_bus_has_no_files(written):
    root, (_, scene) = written
    assert not scene.can_bus and scene.scenario.ego.status is None
    assert not list((root / "can_bus").glob(f"{scene.name}_*"))
    with pytest.raises(FileNotFoundError):
        NuScenesCanBus(dataroot=str(root)).get_messages(scene.name, "pose")


def test_sweep_headings_interpolate_across_pi(tmp_path):
    """An ego turning through the -x direction: the sweeps' headings lie between their steps'."""
    name, s = procedural_scenarios(1, seed0=5, duration_s=3.0)[0]
    yaw = np.linspace(np.pi - 0.3, np.pi + 0.3, s.num_steps)
    s = dataclasses.replace(s, ego=dataclasses.replace(s.ego, yaw=wrap_angle(yaw)))
    (scene,) = write_nuscenes_root(tmp_path, [(name, s)])
    nusc = NuScenes(VERSION, str(tmp_path), verbose=False)
    steps = _step_utimes(scene)
    lidar = [r for r in nusc.sample_data if r["channel"] == "LIDAR_TOP"]
    assert len(lidar) == 10 * ((s.num_steps - 1) // 5) + 1
    for r in lidar:
        got = Quaternion(nusc.get("ego_pose", r["ego_pose_token"])["rotation"]).yaw_pitch_roll[0]
        assert wrap_angle(got - np.interp(r["timestamp"], steps, yaw)) == pytest.approx(0.0, abs=1e-6)


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_writer_is_deterministic(tmp_path):
    scenes = procedural_scenarios(1, seed0=5, duration_s=3.0)
    a, b, c = (
        write_nuscenes_root(tmp_path / name, scenes, seed=seed)
        for name, seed in (("a", 0), ("b", 0), ("c", 1))
    )
    files = _files(tmp_path / "a")
    assert len(files) > 20 and files == _files(tmp_path / "b")
    assert json.loads(files["v1.0-mini/sample.json"]) != json.loads(
        _files(tmp_path / "c")["v1.0-mini/sample.json"]
    )
    np.testing.assert_array_equal(a[0].keyframe_times, b[0].keyframe_times)
    assert not np.array_equal(a[0].keyframe_times, c[0].keyframe_times)


def test_writer_rejects_what_nuscenes_cannot_hold(tmp_path):
    scenes = procedural_scenarios(1, duration_s=1.0)
    with pytest.raises(ValueError, match="location"):
        write_nuscenes_root(tmp_path, scenes, location="springfield")
    with pytest.raises(ValueError, match="scene-0123"):
        write_nuscenes_root(tmp_path, [("scene-61", scenes[0][1])])
    with pytest.raises(ValueError, match="flags"):
        write_nuscenes_root(tmp_path, scenes, can_bus=[True, False])
    assert sorted(CAMERAS) == sorted(CAMERA_YAW_DEG)
