"""The ScenarioNet reader: a tiny hand-built pickle (always), bad inputs, and the two real scenes."""

from __future__ import annotations

import copy
import math
import os
import pickle
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from real_scenes import REAL_DIR, REAL_SCENES

from ntt.geometry import arc_length, interpolate_at, point_to_polyline
from ntt.sample.builder import build_samples
from ntt.sample.config import SampleConfig
from ntt.scenario.errors import DataError
from ntt.scenario.scenarionet import read_scenarionet
from ntt.scenario.validate import validate_scenario
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE

# ---------------------------------------------------------------- a tiny scene from scratch


def state(xy: np.ndarray, length: float, width: float, valid: np.ndarray | None = None) -> dict:
    steps = len(xy)
    vel = np.gradient(xy, 0.1, axis=0)
    return {
        "position": np.concatenate([xy, np.zeros((steps, 1))], 1),
        "heading": np.arctan2(vel[:, 1], vel[:, 0]) * (np.linalg.norm(vel, axis=1) > 0),
        "velocity": vel,
        "valid": np.ones(steps) if valid is None else valid.astype(float),
        "length": np.full((steps, 1), length),
        "width": np.full((steps, 1), width),
        "height": np.full((steps, 1), 1.5),
    }


def lane_feature(x0: float, x1: float, polygon: bool = True) -> dict:
    xs = np.arange(x0, x1 + 0.5, 1.0)
    feat = {"type": "LANE_SURFACE_STREET", "polyline": np.stack([xs, 0 * xs, 0 * xs], 1)}
    if polygon:
        feat["polygon"] = np.array([[x0, -1.75], [x1, -1.75], [x1, 1.75], [x0, 1.75], [x0, -1.75]])
    return feat


def tiny_raw(steps: int = 61, speed: float = 10.0) -> dict:
    """Ego drives +x at ``speed`` on lane a (-20..40 m) then lane b (40..100 m); a connector
    (no polygon) follows b; agents of every kind; one unknown track and map-feature type."""
    t = np.arange(steps) * 0.1
    ego_xy = np.stack([speed * t, 0 * t], 1)
    car_valid = np.arange(steps) >= 5
    car = state(ego_xy - [10.0, 0.0], 4.5, 1.9, car_valid)
    car["length"][car_valid] = np.where(np.arange(car_valid.sum()) % 3 == 0, 4.9, 4.5)[:, None]
    car["length"][~car_valid] = 99.0
    still = np.tile([30.0, 3.0], (steps, 1))
    ang = np.radians(10.0)
    conn = np.stack([100 + np.arange(21) * math.cos(ang), np.arange(21) * math.sin(ang), np.full(21, ang)], 1)
    return {
        "id": "toy-scene",
        "version": "test",
        "length": steps,
        "metadata": {
            "dataset": "nuscenes",
            "map": "toy-map",
            "scenario_id": "toy-scene",
            "scenario_token": "tok",
            "sample_rate": 0.1,
            "ts": t,
            "sdc_id": "ego",
        },
        "tracks": {
            "ego": {"type": "VEHICLE", "state": state(ego_xy, 1.73, 4.08), "metadata": {}},
            "car": {"type": "VEHICLE", "state": car, "metadata": {}},
            "ped": {"type": "PEDESTRIAN", "state": state(still + [0, 2], 0.6, 0.7), "metadata": {}},
            "bike": {"type": "CYCLIST", "state": state(still - [5, 0], 1.8, 0.6), "metadata": {}},
            "cone": {"type": "TRAFFIC_CONE", "state": state(still, 0.4, 0.4), "metadata": {}},
            "bus": {"type": "BUS", "state": state(still, 12.0, 2.5), "metadata": {}},
            "ghost": {"type": "VEHICLE", "state": state(still, 4, 2, np.zeros(steps)), "metadata": {}},
        },
        "dynamic_map_states": {},
        "map_features": {
            "a": lane_feature(-20.0, 40.0),
            "b": lane_feature(40.0, 100.0),
            "c": {"type": "LANE_SURFACE_STREET", "polyline": conn, "speed_limit_kmh": 100},
            "div": {"type": "ROAD_LINE_BROKEN_SINGLE_WHITE", "polyline": [[-20, 1.75], [100, 1.75]]},
            "yel": {"type": "ROAD_LINE_SOLID_SINGLE_YELLOW", "polyline": [[-20, 5.25], [100, 5.25]]},
            "edge": {"type": "ROAD_LINE_SOLID_SINGLE_WHITE", "polyline": [[-20, -1.75], [100, -1.75]]},
            "cw": {"type": "CROSSWALK", "polygon": [[50, -2], [53, -2], [53, 2], [50, 2], [50, -2]]},
            "bump": {"type": "SPEED_BUMP", "polygon": [[20, -2], [21, -2], [21, 2]]},
        },
    }


def write(tmp_path: Path, obj: object, name: str = "toy.pkl") -> Path:
    path = tmp_path / name
    path.write_bytes(pickle.dumps(obj))
    return path


def test_tiny_scene_maps_every_field(tmp_path):
    scn = read_scenarionet(write(tmp_path, tiny_raw()))
    m = scn.map
    assert (scn.scenario_id, scn.source, scn.dt, scn.num_steps) == ("toy-scene", "scenarionet", 0.1, 61)
    assert m.num_lanes == 3 and m.lane_is_connector.tolist() == [False, False, True]
    np.testing.assert_allclose(m.lane_width, 3.5)  # rectangles 3.5 m wide; connector: their median
    assert m.lane_successors == [[1], [2], []]
    assert m.divider_solid.tolist() == [False, True] and len(m.boundaries) == 1
    assert len(m.crossings) == 1 and m.crossings[0].shape == (4, 2)  # ring opened
    assert len(m.drivable) == 3 and m.drivable[0].shape == (4, 2)
    # the connector's drivable strip spans +-1.75 m about its centerline
    d = [point_to_polyline(p, m.lanes[2])[0] for p in m.drivable[2]]
    np.testing.assert_allclose(d, 1.75, atol=1e-9)
    assert scn.agents.ids == ["car", "ped", "bike", "cone"]
    assert scn.agents.cls.tolist() == [VEHICLE, PEDESTRIAN, CYCLIST, OBSTACLE]
    car_len = np.where(np.arange(56) % 3 == 0, 4.9, 4.5)
    assert scn.agents.length[0] == pytest.approx(np.median(car_len))  # invalid steps' 99 ignored
    assert scn.agents.valid[0].sum() == 56
    assert (scn.ego.length, scn.ego.width) == (4.08, 1.73)
    assert scn.meta["ego_size_swapped"] is True
    assert scn.meta["ignored_tracks"] == {"BUS": 1} and scn.meta["agents_without_valid_steps"] == 1
    assert scn.meta["ignored_map_features"] == {"SPEED_BUMP": 1}
    assert scn.meta["lane_ids"] == ["a", "b", "c"]
    assert (scn.meta["file"], scn.meta["map"], scn.meta["keyframe_stride"]) == ("toy.pkl", "toy-map", 5)
    assert scn.route.lanes == [0, 1]
    np.testing.assert_array_equal(scn.route.polyline[[0, -1]], scn.ego.xy[[0, -1]])
    assert arc_length(scn.route.polyline)[-1] == pytest.approx(60.0)


def test_ego_size_not_swapped_when_already_right(tmp_path):
    raw = tiny_raw()
    raw["tracks"]["ego"]["state"].update(length=np.full((61, 1), 4.5), width=np.full((61, 1), 1.9))
    scn = read_scenarionet(write(tmp_path, raw))
    assert (scn.ego.length, scn.ego.width, scn.meta["ego_size_swapped"]) == (4.5, 1.9, False)


def test_lane_without_polygon_is_no_connector_outside_nuscenes(tmp_path):
    raw = tiny_raw()
    raw["metadata"]["dataset"] = "waymo"
    assert not read_scenarionet(write(tmp_path, raw)).map.lane_is_connector.any()


def test_short_route_is_extended_to_50_m(tmp_path):
    scn = read_scenarionet(write(tmp_path, tiny_raw(speed=5.0)))  # the ego drives 30 m
    assert arc_length(scn.route.polyline)[-1] == pytest.approx(50.0)
    assert scn.meta["route_extended_m"] == pytest.approx(20.0)
    np.testing.assert_allclose(scn.route.polyline[-1], [50.0, 0.0])


@pytest.mark.parametrize("speed", [0.0, 0.1])
def test_waiting_ego_is_read_and_its_route_follows_the_lane_graph(tmp_path, speed):
    scn = read_scenarionet(write(tmp_path, tiny_raw(speed=speed)))  # moves 0 / 0.6 m in 6 s
    assert scn.route.lanes == [0, 1]  # the lane it stands in (a), then its successor b
    np.testing.assert_allclose(scn.route.polyline[-1], [50.0, 0.0])
    np.testing.assert_allclose(scn.route.polyline[:, 1], 0.0)
    assert scn.meta["route_extended_m"] == pytest.approx(50.0 - 6 * speed)
    samples = build_samples(scn, SampleConfig())
    assert len(samples) > 0 and all(np.isfinite(s["nav_path"]).all() for s in samples)


def test_agent_nan_at_every_step_is_dropped_and_counted(tmp_path):
    raw = tiny_raw()
    raw["tracks"]["ped"]["state"]["position"][:] = np.nan
    scn = read_scenarionet(write(tmp_path, raw))
    assert scn.agents.ids == ["car", "bike", "cone"] and scn.meta["agents_dropped_nonfinite"] == 1


def test_nonfinite_other_agent(tmp_path):
    raw = tiny_raw()
    raw["tracks"]["car"]["state"]["position"][2, 0] = np.nan  # invalid step: ignored
    raw["tracks"]["car"]["state"]["position"][[20, 30], 1] = np.inf  # valid steps: invalidated
    scn = read_scenarionet(write(tmp_path, raw))
    assert scn.meta["agent_steps_invalidated"] == 2
    assert not scn.agents.valid[0, [20, 30]].any() and scn.agents.valid[0].sum() == 54
    assert np.isfinite(scn.agents.xy).all()


def edit(key_path: tuple, value=None, delete: bool = False):
    def apply(raw: dict) -> dict:
        node = raw
        for k in key_path[:-1]:
            node = node[k]
        if delete:
            del node[key_path[-1]]
        else:
            node[key_path[-1]] = value(node[key_path[-1]]) if callable(value) else value
        return raw

    return apply


def nan_row(k: int):
    def f(a):
        a = np.array(a, dtype=float)
        a[k] = np.nan
        return a

    return f


BAD = {
    "missing tracks": (edit(("tracks",), delete=True), "missing key 'tracks'"),
    "missing sdc_id": (edit(("metadata", "sdc_id"), delete=True), "missing key 'sdc_id'"),
    "ego not in tracks": (edit(("metadata", "sdc_id"), "nobody"), r"'nobody'\) is not in tracks"),
    "missing heading": (edit(("tracks", "car", "state", "heading"), delete=True), "missing key 'heading'"),
    "missing type": (edit(("map_features", "a", "type"), delete=True), "missing key 'type'"),
    "tracks not dict": (edit(("tracks",), [1, 2]), "tracks is a list"),
    "state wrong shape": (edit(("tracks", "car", "state", "velocity"), lambda a: a[:-1]), "has shape"),
    "state not numeric": (edit(("tracks", "ped", "state", "heading"), "north"), "not a numeric array"),
    "ego nan": (edit(("tracks", "ego", "state", "position"), nan_row(7)), "ego position is non-finite"),
    "ego invalid step": (edit(("tracks", "ego", "state", "valid"), nan_row(3)), "ego track is invalid"),
    "ego inf heading": (edit(("tracks", "ego", "state", "heading"), lambda a: a + np.inf), "ego heading"),
    "lane nan": (edit(("map_features", "b", "polyline"), nan_row(2)), r"b\.polyline has non-finite"),
    "no lanes": (lambda r: edit(("map_features",), {"d": r["map_features"]["div"]})(r), "no lanes"),
    "sample rate": (edit(("metadata", "sample_rate"), 0.2), "sample_rate"),
    "bad length": (edit(("length",), "long"), "'length' is 'long'"),
    "too short": (lambda r: tiny_raw(steps=45), "shorter than 5.0 s"),
    "ego off the map": (
        edit(("tracks", "ego", "state", "position"), lambda a: a + [0.0, 1e9, 0.0]),
        "1e[+]?09 m from the nearest lane at step 0",
    ),
    "agents all nan": (lambda r: all_agents_nan(r), "all 4 agents are non-finite"),
}


def jump(a, k: int) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[k, 0] = 1e9
    return a


def all_agents_nan(raw: dict) -> dict:
    for tid in ("car", "ped", "bike", "cone"):
        raw["tracks"][tid]["state"]["position"][:] = np.nan
    return raw


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_raises_naming_file_and_scene(tmp_path, name):
    breaker, pattern = BAD[name]
    path = write(tmp_path, breaker(tiny_raw()))
    with pytest.raises(DataError, match=pattern) as info:
        read_scenarionet(path)
    assert str(info.value).startswith(f"{path} [scene toy-scene]: ")


@pytest.mark.parametrize(
    ("payload", "pattern"),
    [
        (b"not a pickle at all", "corrupt or truncated pickle"),
        (pickle.dumps(tiny_raw())[:5000], "corrupt or truncated pickle"),
        (pickle.dumps([1, 2, 3]), "holds a list"),
        (b"", "corrupt or truncated pickle"),
    ],
)
def test_unreadable_files_raise(tmp_path, payload, pattern):
    path = tmp_path / "bad.pkl"
    path.write_bytes(payload)
    with pytest.raises(DataError, match=pattern) as info:
        read_scenarionet(path)
    assert str(info.value).startswith(str(path))


def test_missing_file_raises(tmp_path):
    with pytest.raises(DataError, match="cannot read the file"):
        read_scenarionet(tmp_path / "absent.pkl")


# ---------------------------------------------------------------- the two real nuScenes scenes


@pytest.fixture(scope="module", params=REAL_SCENES)
def real(request):
    path = REAL_DIR / request.param
    if not path.exists():
        pytest.skip(
            f"real ScenarioNet scenes not found at {REAL_DIR} (set NTT_SHARED_DATA to the shared data dir)"
        )
    with path.open("rb") as f:
        raw = pickle.load(f)
    return raw, read_scenarionet(path)


def test_real_counts_match_the_pickle(real):
    raw, scn = real
    types = Counter(f["type"] for f in raw["map_features"].values())
    m = scn.map
    assert m.num_lanes == types["LANE_SURFACE_STREET"]
    assert len(m.dividers) == types["ROAD_LINE_BROKEN_SINGLE_WHITE"] + types["ROAD_LINE_SOLID_SINGLE_YELLOW"]
    assert int(m.divider_solid.sum()) == types["ROAD_LINE_SOLID_SINGLE_YELLOW"]
    assert len(m.boundaries) == types["ROAD_LINE_SOLID_SINGLE_WHITE"]
    no_polygon = sum(
        "polygon" not in f for f in raw["map_features"].values() if f["type"] == "LANE_SURFACE_STREET"
    )
    assert int(m.lane_is_connector.sum()) == no_polygon > 0
    assert scn.agents.num_agents == len(raw["tracks"]) - 1
    assert ((m.lane_width >= 2.5) & (m.lane_width <= 5.0)).all()
    agent = scn.agents.ids[0]
    st = raw["tracks"][agent]["state"]
    assert scn.agents.length[0] == pytest.approx(np.median(st["length"][st["valid"] > 0]))


def test_real_ego_matches_the_file(real):
    raw, scn = real
    st = raw["tracks"][raw["metadata"]["sdc_id"]]["state"]
    np.testing.assert_array_equal(scn.ego.xy[::5], st["position"][::5, :2])
    np.testing.assert_array_equal(scn.ego.yaw[::5], st["heading"][::5])
    assert (scn.ego.length, scn.ego.width) == pytest.approx((4.08, 1.73))
    assert scn.meta["keyframe_stride"] == 5 and scn.meta["map"] == raw["metadata"]["map"]


def test_real_successors_are_geometrically_consistent(real):
    _, scn = real
    lanes = scn.map.lanes
    pairs = [(i, j) for i, succ in enumerate(scn.map.lane_successors) for j in succ]
    assert len(pairs) > 100
    for i, j in pairs:
        assert np.linalg.norm(lanes[i][-1] - lanes[j][0]) <= 1.5
        a, b = lanes[i][-1] - lanes[i][-2], lanes[j][1] - lanes[j][0]
        cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
        assert cos >= math.cos(math.radians(30)) - 1e-9


def test_real_neighbours_are_abreast_and_on_their_side(real):
    _, scn = real
    m = scn.map
    assert (m.lane_left >= 0).sum() > 50 and (m.lane_right >= 0).sum() > 50
    for side, nb in ((1.0, m.lane_left), (-1.0, m.lane_right)):
        for i in np.flatnonzero(nb >= 0):
            lane, other = m.lanes[i], m.lanes[nb[i]]
            half = arc_length(lane)[-1] / 2
            mid, ahead = interpolate_at(lane, np.array([half, half + 0.1]))
            dist, s = point_to_polyline(mid, other)
            assert 2.0 <= dist <= 4.5 + 0.5
            foot = interpolate_at(other, np.array([s]))[0]
            d, rel = ahead - mid, foot - mid
            assert side * (d[0] * rel[1] - d[1] * rel[0]) > 0
            assert m.lane_road[i] == m.lane_road[nb[i]]


def test_real_route_is_the_whole_ego_drive(real):
    _, scn = real
    route, ego = scn.route, scn.ego
    np.testing.assert_array_equal(route.polyline[0], ego.xy[0])
    np.testing.assert_array_equal(route.polyline[-1], ego.xy[-1])
    assert arc_length(route.polyline)[-1] == pytest.approx(arc_length(ego.xy)[-1], rel=0.01)
    assert scn.meta["route_extended_m"] == 0.0  # both drives are longer than 50 m
    m = scn.map
    assert len(route.lanes) >= 3
    for a, b in zip(route.lanes[:-1], route.lanes[1:], strict=True):
        assert b in m.lane_successors[a] or b in (m.lane_left[a], m.lane_right[a])
    for lane in route.lanes:
        assert min(point_to_polyline(p, m.lanes[lane])[0] for p in ego.xy) < 2.0


def test_real_scene_labels_decision_samples_with_their_exits(real):
    # the lane graph is inferred here; each scene approaches a junction with two exits early on
    _, scn = real
    samples = build_samples(scn, SampleConfig())
    decision = [s for s in samples if s["decision"]]
    assert 1 <= len(decision) < len(samples)
    for s in samples:
        x, k = len(s["exit_nav"]), len(s["exit_lane_exit"])
        assert (x >= 2 and k >= x) if s["decision"] else x == k == 0
        assert s["exit_lanes"].shape == (k, 20, 2) and np.isfinite(s["exit_lanes"]).all()
        if s["decision"]:
            np.testing.assert_array_equal(s["exit_nav"][0], s["nav_path"])
            assert set(s["exit_lane_exit"].tolist()) == set(range(x))


def test_real_scene_validates_again_unchanged(real):
    _, scn = real
    again = validate_scenario(copy.deepcopy(scn))
    assert again.meta == scn.meta
    np.testing.assert_array_equal(again.route.polyline, scn.route.polyline)


# ---------------------------------------------------------------- modified copies of a real scene


def real_raw(name: str = REAL_SCENES[0]) -> dict:
    path = REAL_DIR / name
    if not path.exists():
        pytest.skip(f"real ScenarioNet scenes not found at {REAL_DIR}")
    with path.open("rb") as f:
        return pickle.load(f)


def ego_state(raw: dict) -> dict:
    return raw["tracks"][raw["metadata"]["sdc_id"]]["state"]


# Reads a pickle under a 3 GiB address-space limit: a regression that allocates by the scene's
# coordinates fails with MemoryError here instead of taking the machine.
GUARDED_READ = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from ntt.scenario.errors import DataError
from ntt.scenario.scenarionet import read_scenarionet
try:
    read_scenarionet(sys.argv[1])
except DataError as e:
    print("DataError:", e)
"""


def guarded_read(path: Path) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parents[1] / "src"), env.get("PYTHONPATH", "")]
    )
    proc = subprocess.run(
        [sys.executable, "-c", GUARDED_READ, str(path)], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


ABSURD = {
    "ego jump": (edit(("tracks", "ego", "state", "position"), lambda a: jump(a, 30)), "ego jumps 1e[+]?09 m"),
    "absurd lane": (edit(("map_features", "b", "polyline"), lambda a: jump(a, 3)), "map polylines are"),
}


@pytest.mark.parametrize("name", sorted(ABSURD))
def test_absurd_coordinates_are_rejected_under_a_memory_guard(tmp_path, name):
    breaker, pattern = ABSURD[name]
    path = write(tmp_path, breaker(tiny_raw()))
    out = guarded_read(path)
    assert out.startswith(f"DataError: {path} [scene toy-scene]: ") and re.search(pattern, out), out


def test_real_scene_with_one_absurd_ego_position_is_rejected_fast(tmp_path):
    raw = real_raw()
    ego_state(raw)["position"][100, 0] = 1e9  # one step 1e9 m away (2e9 m of route to resample)
    path = write(tmp_path, raw, "jump.pkl")
    out = guarded_read(path)
    assert out.startswith(
        f"DataError: {path} [scene {raw['metadata']['scenario_id']}]: the ego jumps 1e+09 m"
    )


def test_real_scene_with_the_ego_far_from_its_map_is_rejected(tmp_path):
    raw = real_raw()
    ego_state(raw)["position"][:, :2] += 1e9
    path = write(tmp_path, raw, "far.pkl")
    assert "m from the nearest lane at step 0 (> 50.0 m): the map does not cover" in guarded_read(path)


def test_real_scene_where_the_ego_waits_is_read_with_a_lane_route(tmp_path):
    raw = real_raw()
    st = ego_state(raw)
    st["position"][:] = st["position"][0]  # waits where it starts the whole scene
    st["heading"][:] = st["heading"][0]
    st["velocity"][:] = 0.0
    scn = read_scenarionet(write(tmp_path, raw, "wait.pkl"))
    route, m = scn.route, scn.map
    assert len(route.lanes) >= 2 and scn.meta["route_extended_m"] == pytest.approx(50.0, abs=0.1)
    assert arc_length(route.polyline)[-1] == pytest.approx(50.0, abs=0.1)
    for a, b in zip(route.lanes[:-1], route.lanes[1:], strict=True):
        assert b in m.lane_successors[a]
    for p in route.polyline[1:]:  # past the ego's spot the route runs on the route's lanes
        assert min(point_to_polyline(p, m.lanes[k])[0] for k in route.lanes) < 1e-6
    samples = build_samples(scn, SampleConfig())
    assert len(samples) == len(build_samples(read_scenarionet(REAL_DIR / REAL_SCENES[0]), SampleConfig()))
