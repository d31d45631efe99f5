"""The nuScenes reader (ntt.scenario.nuscenes) on a data root the tests write in the v1.0 schema
(ntt.scenario.nuscenes.synthetic: procedural scenes, so the truth is known), read through the
devkit's own classes; and, where ``NUSCENES_DATAROOT`` points at v1.0-mini, the invariants on the
real scenes. Needs nuscenes-devkit (the extra ``ntt[nuscenes]``); skips without it."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("nuscenes", reason="nuscenes-devkit not installed: pip install -e '.[nuscenes]'")

from ntt.data.splits import split_plan  # noqa: E402
from ntt.data.storage import ensure_split  # noqa: E402
from ntt.frames import wrap_angle  # noqa: E402
from ntt.sample.builder import build_samples  # noqa: E402
from ntt.sample.config import RasterConfig, SampleConfig  # noqa: E402
from ntt.scenario.errors import DataError  # noqa: E402
from ntt.scenario.nuscenes import devkit  # noqa: E402
from ntt.scenario.nuscenes import reader as reader_module  # noqa: E402
from ntt.scenario.nuscenes.map import LAYERS, crop_box  # noqa: E402
from ntt.scenario.nuscenes.reader import NuScenesConfig, read_nuscenes, read_scene  # noqa: E402
from ntt.scenario.nuscenes.routes import latlon_to_map, map_origins  # noqa: E402
from ntt.scenario.nuscenes.synthetic import (  # noqa: E402
    LIDAR_TRANSLATION,
    REAR_AXLE_TO_CENTRE,
    write_nuscenes_root,
)
from ntt.scenario.nuscenes.tracks import quaternion_yaw  # noqa: E402
from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario  # noqa: E402
from ntt.vocabulary import AGENT_CLASSES, ROUTE_SOURCES  # noqa: E402

SCENES = ("scene-0061", "scene-0103", "scene-0553")  # two of mini_train, one of mini_val
SHORT = TrafficConfig(duration_s=12.0)
REAL_ROOT = os.environ.get("NUSCENES_DATAROOT", "")


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """A data root of 3 procedural scenes (the second without CAN bus) and the writer's records."""
    root = tmp_path_factory.mktemp("nuscenes")
    scenarios = [generate_scenario(seed, TownStyle.default(), SHORT) for seed in (1, 2, 3)]
    scenes = write_nuscenes_root(root, list(zip(SCENES, scenarios, strict=True)), can_bus=[True, False, True])
    return root, {s.name: s for s in scenes}


def _cfg(root: Path, **kw) -> NuScenesConfig:
    return NuScenesConfig(dataroot=str(root), version="v1.0-mini", **kw)


@pytest.fixture(scope="module")
def scenes(synthetic):
    root, _ = synthetic
    return {name: read_nuscenes(_cfg(root, reference="rear_axle"), name) for name in SCENES}


@pytest.fixture(scope="module", params=["synthetic", "real"])
def devkit_scenes(request, synthetic):
    """(data root, {name: Scenario, reference rear_axle}) for the invariants against the devkit's
    own records: the tests' root, and the real v1.0-mini where NUSCENES_DATAROOT points at one."""
    if request.param == "synthetic":
        root, names = synthetic[0], SCENES
    elif not REAL_ROOT:
        pytest.skip("NUSCENES_DATAROOT is not set (a v1.0-mini data root)")
    else:
        root = Path(REAL_ROOT)
        names = [s["name"] for s in devkit.open_root(REAL_ROOT, "v1.0-mini").nusc.scene]
    return root, {name: read_nuscenes(_cfg(root, reference="rear_axle"), name) for name in names}


def _heading(yaw: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)


# ---- time, ego, agents -------------------------------------------------------------------------


def test_key_frames_are_steps_5k_and_the_ego_is_the_devkit_pose_there(devkit_scenes):
    root, scenes = devkit_scenes
    nusc = devkit.open_root(str(root), "v1.0-mini").nusc
    for scn in scenes.values():
        tokens = scn.meta["sample_tokens"]
        assert scn.num_steps == 5 * (len(tokens) - 1) + 1
        for k, token in enumerate(tokens):
            sd = nusc.get("sample_data", nusc.get("sample", token)["data"]["LIDAR_TOP"])
            pose = nusc.get("ego_pose", sd["ego_pose_token"])
            np.testing.assert_allclose(scn.ego.xy[5 * k], pose["translation"][:2], atol=1e-9)
            assert abs(wrap_angle(scn.ego.yaw[5 * k] - quaternion_yaw(pose["rotation"]))) < 1e-9


def test_the_ego_track_is_the_procedural_drive_at_every_step(synthetic, scenes):
    """rear axle + REAR_AXLE_TO_CENTRE along the heading - offset = the procedural box centre."""
    _, written = synthetic
    for name, scn in scenes.items():
        truth, offset = written[name].scenario, written[name].offset
        centre = scn.ego.xy + REAR_AXLE_TO_CENTRE * _heading(scn.ego.yaw) - offset
        T = scn.num_steps
        assert np.abs(centre - truth.ego.xy[:T]).max() < 0.05
        assert np.abs(wrap_angle(scn.ego.yaw - truth.ego.yaw[:T])).max() < 0.01


def test_the_lidar_reference_moves_the_track_forward_by_the_lidar_offset(synthetic, scenes):
    root, _ = synthetic
    lidar = read_nuscenes(_cfg(root), SCENES[0])
    rear = scenes[SCENES[0]]
    forward = LIDAR_TRANSLATION[0] * _heading(rear.ego.yaw)
    np.testing.assert_allclose(lidar.ego.xy, rear.ego.xy + forward, atol=1e-6)
    np.testing.assert_allclose(lidar.ego.yaw, rear.ego.yaw)
    assert lidar.meta["reference"] == "lidar" and rear.meta["reference"] == "rear_axle"


def test_agents_at_key_frames_are_the_annotated_boxes_in_wlh_order(devkit_scenes):
    root, scenes = devkit_scenes
    nusc = devkit.open_root(str(root), "v1.0-mini").nusc
    for scn in scenes.values():
        checked = 0
        for k, token in enumerate(scn.meta["sample_tokens"]):
            for ann_token in nusc.get("sample", token)["anns"]:
                ann = nusc.get("sample_annotation", ann_token)
                if ann["instance_token"] not in scn.agents.ids:  # not of the 10 detection classes
                    continue
                a = scn.agents.ids.index(ann["instance_token"])
                assert scn.agents.valid[a, 5 * k]
                np.testing.assert_allclose(scn.agents.xy[a, 5 * k], ann["translation"][:2], atol=1e-9)
                w, length, _ = ann["size"]
                assert (scn.agents.width[a], scn.agents.length[a]) == pytest.approx((w, length))
                assert abs(wrap_angle(scn.agents.yaw[a, 5 * k] - quaternion_yaw(ann["rotation"]))) < 1e-9
                checked += 1
        assert checked > 20


def test_each_instance_is_its_procedural_agent(synthetic, scenes):
    """Against the truth: each instance is its agent, offset, at every valid key frame."""
    _, written = synthetic
    scn = scenes[SCENES[0]]
    truth, offset = written[SCENES[0]].scenario, written[SCENES[0]].offset
    instance_agent = written[SCENES[0]].instance_agent
    for a, token in enumerate(scn.agents.ids):
        b = instance_agent[token]
        keys = np.flatnonzero(scn.agents.valid[a])
        keys = keys[keys % 5 == 0]
        np.testing.assert_allclose(scn.agents.xy[a, keys], truth.agents.xy[b, keys] + offset, atol=1e-6)
        assert AGENT_CLASSES[scn.agents.cls[a]] == AGENT_CLASSES[truth.agents.cls[b]]
        assert (scn.agents.length[a], scn.agents.width[a]) == pytest.approx(
            (truth.agents.length[b], truth.agents.width[b]), abs=1e-6
        )


def test_a_box_of_a_known_quaternion_lands_where_it_should_in_the_ego_frame(devkit_scenes):
    """A sample's agent box (ego frame at t0) from the devkit's own Box of the annotation and the
    rear-axle ego pose: position R(-yaw_ego) (box - ego), yaw = box yaw - ego yaw (pyquaternion)."""
    from pyquaternion import Quaternion

    root, scenes = devkit_scenes
    nusc = devkit.open_root(str(root), "v1.0-mini").nusc
    scn = next(iter(scenes.values()))
    sample = build_samples(scn, SampleConfig(pad_history=True, raster=RasterConfig(noise=False)))[8]
    t0 = int(sample["meta"][1])
    token = scn.meta["sample_tokens"][t0 // 5]
    lidar = nusc.get("sample_data", nusc.get("sample", token)["data"]["LIDAR_TOP"])
    pose = nusc.get("ego_pose", lidar["ego_pose_token"])
    ego_yaw = Quaternion(pose["rotation"]).yaw_pitch_roll[0]
    inverse = Quaternion(pose["rotation"]).inverse
    matched = 0
    for ann_token in nusc.get("sample", token)["anns"]:
        box = nusc.get_box(ann_token)
        box.translate(-np.asarray(pose["translation"]))
        box.rotate(inverse)  # the devkit's own global -> vehicle frame
        hits = np.flatnonzero(np.linalg.norm(sample["agent_box"][:, :2] - box.center[:2], axis=1) < 1e-3)
        if len(hits):
            (row,) = hits
            assert abs(wrap_angle(sample["agent_box"][row, 4] - box.orientation.yaw_pitch_roll[0])) < 1e-5
            assert sample["agent_box"][row, 2:4] == pytest.approx([box.wlh[1], box.wlh[0]], abs=1e-5)
            matched += 1
    assert matched >= 3
    assert abs(ego_yaw - scn.ego.yaw[t0]) < 1e-9


def test_agents_between_key_frames_are_interpolated_and_moving_ones_have_velocity(scenes):
    scn = scenes[SCENES[0]]
    tr = scn.agents
    a = int(np.argmax(np.linalg.norm(tr.vel[:, 10], axis=1) * tr.valid[:, 10]))
    assert tr.valid[a, 10:16].all()
    mid = 0.5 * (tr.xy[a, 10] + tr.xy[a, 15])
    np.testing.assert_allclose(0.5 * (tr.xy[a, 12] + tr.xy[a, 13]), mid, atol=1e-6)  # linear in time
    speed = np.linalg.norm(tr.vel[a, 10])
    travelled = np.linalg.norm(tr.xy[a, 15] - tr.xy[a, 10]) / 0.5
    assert speed == pytest.approx(travelled, rel=0.25)


# ---- ego status, map, routes, cameras -------------------------------------------------------------


def test_ego_status_comes_from_the_can_bus_or_is_flagged(synthetic, scenes):
    _, written = synthetic
    with_can, without = scenes[SCENES[0]], scenes[SCENES[1]]
    assert with_can.meta["ego_status_source"] == "can_bus"
    assert with_can.ego.status.shape == (with_can.num_steps, 3)
    truth = written[SCENES[0]].scenario.ego
    speed = np.linalg.norm(truth.vel[: with_can.num_steps], axis=1)
    assert np.abs(with_can.ego.status[5:-5, 0] - speed[5:-5]).max() < 0.3
    assert without.ego.status is None and without.meta["ego_status_source"].startswith("poses: ")


def test_the_map_is_the_procedural_map_with_the_graph_of_its_connectivity(synthetic, scenes):
    _, written = synthetic
    scn, truth, offset = scenes[SCENES[0]], written[SCENES[0]].scenario, written[SCENES[0]].offset
    true_lanes = [lane + offset for lane in truth.map.lanes]
    match = []
    for lane in scn.map.lanes:
        gaps = [np.abs(lane[[0, -1]] - t[[0, -1]]).max() for t in true_lanes]
        j = int(np.argmin(gaps))
        assert gaps[j] < 0.05
        match.append(j)
    assert scn.map.lane_is_connector.tolist() == [bool(truth.map.lane_is_connector[j]) for j in match]
    back = {j: i for i, j in enumerate(match)}
    for i, j in enumerate(match):
        expected = sorted(back[s] for s in truth.map.lane_successors[j] if s in back)
        assert scn.map.lane_successors[i] == expected
    assert scn.map.lane_width == pytest.approx(truth.map.lane_width[match], abs=0.05)
    assert len(scn.map.crossings) > 0 and len(scn.map.boundaries) > 0 and len(scn.map.dividers) > 0
    assert scn.map.divider_solid.any() and not scn.map.divider_solid.all()


def test_the_record_index_finds_the_devkits_records_in_a_patch(synthetic, scenes):
    root, _ = synthetic
    handles = devkit.open_root(str(root), "v1.0-mini")
    location = scenes[SCENES[0]].meta["map"]
    nmap, index = handles.map(location), handles.index(location)
    for scn in scenes.values():
        for margin in (0.0, 30.0, 80.0):
            box = crop_box(scn.ego.xy, margin)
            assert index.query(box) == nmap.get_records_in_patch(box, list(LAYERS), mode="intersect")


def test_routes_logged_can_bus_and_latlon(synthetic, tmp_path):
    root, written = synthetic
    name = SCENES[0]
    truth = written[name]
    logged = read_nuscenes(_cfg(root), name)
    np.testing.assert_allclose(logged.route.polyline[0], logged.ego.xy[0], atol=1e-9)
    can = read_nuscenes(_cfg(root, route_source="can_bus"), name)
    route_true = truth.scenario.route.polyline + truth.offset
    d = [np.linalg.norm(route_true - p, axis=1).min() for p in can.route.polyline]
    assert max(d) < 0.5 and can.meta["route_source"] == "CAN bus route message"
    # the same route as a map app gives it: lat / lon by the devkit's own forward formula
    from nuscenes.scripts.export_poses import get_coordinate

    lat0, lon0 = map_origins()[truth.location]
    latlon = [get_coordinate(lat0, lon0, math.atan(x / y), math.hypot(x, y)) for x, y in route_true]
    route_file = tmp_path / "routes.json"
    route_file.write_text(json.dumps({name: latlon}))
    ll = read_nuscenes(_cfg(root, route_source="latlon", route_file=str(route_file)), name)
    d = [np.linalg.norm(route_true - p, axis=1).min() for p in ll.route.polyline]
    assert max(d) < 0.5
    with pytest.raises(DataError, match="no CAN bus route"):
        read_nuscenes(_cfg(root, route_source="can_bus"), SCENES[1])
    # each source flagged in the Scenario and in every Sample
    for scn, source in ((logged, "logged"), (can, "can_bus"), (ll, "latlon")):
        assert scn.route.source == source
        keys = {int(s["route_source"]) for s in build_samples(scn, SampleConfig(pad_history=True))}
        assert keys == {ROUTE_SOURCES.index(source)}


def test_latlon_to_map_inverts_the_devkits_forward_formula():
    from nuscenes.scripts.export_poses import get_coordinate

    origin = map_origins()["singapore-onenorth"]
    pts = np.array([[10.0, 20.0], [1500.0, 30.0], [800.0, 1900.0]])
    latlon = np.array([get_coordinate(*origin, math.atan(x / y), math.hypot(x, y)) for x, y in pts])
    np.testing.assert_allclose(latlon_to_map(latlon, origin), pts, atol=0.01)


def test_cameras_carry_files_and_calibration_per_key_frame(devkit_scenes):
    root, scenes = devkit_scenes
    for scn in scenes.values():
        rig = scn.cameras
        K = len(scn.meta["sample_tokens"])
        assert rig.intrinsics.shape == (K, 6, 3, 3) and rig.sensor2ego.shape == (K, 6, 4, 4)
        assert rig.ego2global.shape == (K, 6, 4, 4) and rig.steps.tolist() == list(range(0, 5 * K, 5))
        assert all(Path(p).is_file() for row in rig.paths for p in row)
        np.testing.assert_allclose(rig.sensor2ego[:, :, 3], np.tile([0, 0, 0, 1.0], (K, 6, 1)))
        front = list(rig.channels).index("CAM_FRONT")
        optical_axis = rig.sensor2ego[0, front, :3, 2]  # camera z (forward) in the vehicle frame: +x
        assert optical_axis[0] > 0.99
    assert read_nuscenes(_cfg(root, cameras=False), next(iter(scenes))).cameras is None


# ---- the VAD protocol ---------------------------------------------------------------------------


def test_fut_valid_samples_from_the_first_key_frame(devkit_scenes):
    """VAD evaluates every key frame with 6 future key frames: K - 6 samples per scene."""
    scn = next(iter(devkit_scenes[1].values()))
    K = len(scn.meta["sample_tokens"])
    padded = build_samples(scn, SampleConfig(pad_history=True))
    assert len(padded) == K - 6
    assert [int(s["meta"][1]) for s in padded] == list(range(0, 5 * (K - 6), 5))
    assert padded[0]["ego_history_mask"].tolist() == [False, False, False, True]
    assert len(build_samples(scn, SampleConfig())) == K - 9
    np.testing.assert_allclose(padded[0]["ego_status"], scn.ego.status[0].astype(np.float32))


def _data_cfg(root: Path, cache: Path, **splits) -> dict:
    return {
        "source": "nuscenes",
        "name": "nuscenes",
        "cache_root": str(cache),
        "seed_base": {"train": 0, "val": 1000000, "test": 2000000},
        "splits": {"train": "mini_train", "val": "mini_val", "test": "mini_val", **splits},
        "reader": {"dataroot": str(root), "version": "v1.0-mini"},
        "sample": {"pad_history": True, "status_window_s": 1.0},
    }


def test_splits_are_the_devkits_official_lists_of_the_scenes_present(synthetic, tmp_path):
    root, _ = synthetic
    cfg = _data_cfg(root, tmp_path, train=["scene-0061", "scene-0553"])
    assert [j.scene for j in split_plan(cfg, "train").jobs] == ["scene-0061", "scene-0553"]
    with pytest.raises(ValueError, match="not in v1.0-mini"):
        split_plan(_data_cfg(root, tmp_path, train="mini_train"), "train")  # 5 of its 8 are absent
    with pytest.raises(ValueError, match="expected a list of scene names or one of"):
        split_plan(_data_cfg(root, tmp_path, val="minival"), "val")


def test_a_conversion_resumes_scene_by_scene(synthetic, tmp_path, monkeypatch):
    root, _ = synthetic
    cfg = _data_cfg(root, tmp_path, train=list(SCENES))
    plan = split_plan(cfg, "train")
    manifest = ensure_split(plan, tmp_path / "out" / "train", workers=1, progress=False)
    assert manifest["num_scenarios"] == 3
    caches = sorted(Path(plan.jobs[0].cache).parent.glob("*.pkl"))
    assert [p.stem for p in caches] == sorted(SCENES)

    def no_conversion(*args, **kwargs):
        raise AssertionError("a cached scene was converted again")

    monkeypatch.setattr(reader_module, "read_nuscenes", no_conversion)
    again = ensure_split(plan, tmp_path / "out2" / "train", workers=1, progress=False)
    assert again["num_samples"] == manifest["num_samples"]
    scn = read_scene(plan.jobs[0].reader, SCENES[0], plan.jobs[0].cache)
    assert scn.scenario_id == SCENES[0]


# ---- bad input ----------------------------------------------------------------------------------


def _copy(root: Path, tmp_path: Path) -> Path:
    out = tmp_path / "root"
    shutil.copytree(root, out)
    return out


def test_a_missing_table_names_the_file(synthetic, tmp_path):
    root = _copy(synthetic[0], tmp_path)
    (root / "v1.0-mini" / "instance.json").unlink()
    with pytest.raises(DataError, match=r"instance\.json.*missing") as err:
        read_nuscenes(_cfg(root), SCENES[0])
    assert err.value.scene == SCENES[0]


def test_an_outdated_map_expansion_is_named(synthetic, tmp_path):
    root = _copy(synthetic[0], tmp_path)
    (path,) = (root / "maps" / "expansion").glob("*.json")
    data = json.loads(path.read_text())
    data["version"] = "1.0"
    path.write_text(json.dumps(data))
    with pytest.raises(DataError, match="outdated map expansion") as err:
        read_nuscenes(_cfg(root), SCENES[0])
    assert path.name in str(err.value)


def test_an_annotation_of_a_missing_instance_names_scene_and_token(synthetic, tmp_path):
    root = _copy(synthetic[0], tmp_path)
    table = root / "v1.0-mini" / "instance.json"
    instances = json.loads(table.read_text())
    gone = instances.pop(0)["token"]
    table.write_text(json.dumps(instances))
    message = rf"references instance {gone}, which instance\.json does not hold"
    with pytest.raises(DataError, match=message) as err:
        read_nuscenes(_cfg(root), SCENES[0])
    assert "(scene-0" in str(err.value)


def test_an_unknown_scene_and_bad_reader_options(synthetic):
    root, _ = synthetic
    with pytest.raises(DataError, match="no such scene"):
        read_nuscenes(_cfg(root), "scene-9999")
    with pytest.raises(ValueError, match="reader.reference"):
        _cfg(root, reference="roof")
    with pytest.raises(ValueError, match="route_file"):
        _cfg(root, route_source="latlon")


def test_ntt_train_runs_end_to_end_on_nuscenes(synthetic, tmp_path):
    """data=nuscenes composes with the training tree: a fast_dev_run trains and tests on the scenes."""
    import torch
    from hydra import compose, initialize_config_dir
    from tiny_run import CONF, TINY_MODEL, TINY_TRAIN

    from ntt.cli.train import train

    root, _ = synthetic
    overrides = [
        f"paths.data_dir={tmp_path / 'data'}",
        f"paths.log_dir={tmp_path / 'logs'}",
        "data=nuscenes",
        f"data.reader.dataroot={root}",
        f"data.splits.train=[{SCENES[0]},{SCENES[2]}]",
        f"data.splits.val=[{SCENES[1]}]",
        f"data.splits.test=[{SCENES[1]}]",
        "data.num_workers=0",
        "data.workers=1",
        "data.batch_size=2",
        *TINY_MODEL,
        *TINY_TRAIN,
        "debug=fast_dev_run",
        "test=true",
    ]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="train", overrides=overrides)
    cfg.paths.output_dir = str(tmp_path / "logs" / "train" / cfg.run_name)
    metrics = train(cfg)
    assert torch.isfinite(torch.tensor(metrics["train/loss"]))
    assert metrics["test/all/n"] > 0
