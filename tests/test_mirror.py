"""Traffic side: the reflected scenario is a left-hand drive whose samples are the right-hand
samples reflected, key by key; the procedural world mirrors the configured share of its seeds."""

import dataclasses

import numpy as np
import pytest

from ntt.frames import wrap_angle
from ntt.sample.builder import build_samples
from ntt.sample.config import NavConfig, RasterConfig, SampleConfig
from ntt.scenario.mirror import mirror_scenario, reflect
from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario, left_hand
from ntt.scenario.schema import CameraRig
from ntt.scenario.validate import validate_scenario
from ntt.vocabulary import LEFT, RIGHT, STRAIGHT

RIGHT_HAND, LEFT_HAND = TownStyle(left_hand_share=0.0), TownStyle(left_hand_share=1.0)
SHORT = TrafficConfig(duration_s=8.0)
EXACT = SampleConfig(nav=NavConfig(noise=False), raster=RasterConfig(noise=False))  # no sensor / route noise

# the road-level route's Douglas-Peucker pass keeps points by float comparisons: the reflected
# route may keep others, a few mm apart
ATOL = {"nav_path": 0.01, "exit_nav": 0.01}
Y = (..., 1)  # the y of a point (..., 2) or of a pose (..., 3)
YAW = (..., 2)  # the yaw of a pose (x, y, yaw)


def negated(x: np.ndarray, *where: tuple) -> np.ndarray:
    out = x.copy()
    for w in where:
        out[w] *= -1
    return out


def reflected_sample(s: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What a sample of the reflected drive must be, from the sample of the original one."""
    box = negated(s["agent_box"], Y, (..., 4))  # x, y, length, width, yaw
    command = {RIGHT: LEFT, LEFT: RIGHT, STRAIGHT: STRAIGHT}[int(s["command"])]
    return {
        **s,
        "map_points": negated(s["map_points"], Y),
        "agent_box": box,
        "agent_vel": negated(s["agent_vel"], Y),
        "agent_future": negated(s["agent_future"], Y, YAW),
        "ego_history": negated(s["ego_history"], Y, YAW),
        "ego_future": negated(s["ego_future"], Y, YAW),
        "ego_status": negated(s["ego_status"], (2,)),  # speed, acceleration, yaw rate
        "command": np.asarray(command, dtype=s["command"].dtype),
        "nav_path": negated(s["nav_path"], Y),
        "exit_nav": negated(s["exit_nav"], Y),
        "exit_lanes": negated(s["exit_lanes"], Y),
        "raster": s["raster"][..., ::-1],  # column 0 = the left edge (ntt.frames)
    }


def test_reflect_negates_y_only_and_copies():
    p = np.array([[1.0, 2.0], [-3.0, -4.0]])
    out = reflect(p)
    np.testing.assert_array_equal(out, [[1.0, -2.0], [-3.0, 4.0]])
    assert p[0, 1] == 2.0  # the input is untouched


def test_mirror_twice_is_the_identity_and_the_side_switches():
    s = generate_scenario(3, RIGHT_HAND, SHORT)
    m = mirror_scenario(s)
    assert (s.meta["traffic_side"], m.meta["traffic_side"]) == ("right", "left")
    np.testing.assert_array_equal(m.map.lane_left, s.map.lane_right)
    np.testing.assert_allclose(wrap_angle(m.ego.yaw + s.ego.yaw), 0.0, atol=1e-12)
    back = mirror_scenario(m)
    assert back.meta == s.meta
    np.testing.assert_allclose(wrap_angle(back.ego.yaw - s.ego.yaw), 0.0, atol=1e-12)
    np.testing.assert_array_equal(back.agents.xy, s.agents.xy)
    np.testing.assert_array_equal(back.map.lane_left, s.map.lane_left)
    for a, b in zip(back.map.drivable, s.map.drivable, strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="traffic_side"):
        mirror_scenario(dataclasses.replace(s, meta={"traffic_side": "middle"}))


def test_a_measured_status_keeps_speed_and_acceleration_and_turns_the_other_way():
    s = generate_scenario(3, RIGHT_HAND, SHORT)
    status = np.column_stack(
        [np.full(s.num_steps, 8.0), np.full(s.num_steps, -1.5), np.full(s.num_steps, 0.2)]
    )
    measured = dataclasses.replace(s, ego=dataclasses.replace(s.ego, status=status))
    m = mirror_scenario(measured)
    np.testing.assert_array_equal(m.ego.status, np.tile([8.0, -1.5, -0.2], (s.num_steps, 1)))
    np.testing.assert_array_equal(mirror_scenario(m).ego.status, status)
    assert status[0, 2] == 0.2  # the input is untouched
    assert mirror_scenario(s).ego.status is None


def test_a_scenario_with_cameras_is_not_mirrored():
    s = generate_scenario(3, RIGHT_HAND, SHORT)
    eye = np.eye(4)[None, None]
    rig = CameraRig(("CAM_FRONT",), np.array([0]), [["/cam/front.jpg"]], np.eye(3)[None, None], eye, eye)
    with pytest.raises(ValueError, match="has cameras: its images cannot be mirrored"):
        mirror_scenario(dataclasses.replace(s, cameras=rig))


@pytest.mark.parametrize("seed", [3, 11])
def test_the_reflected_drive_gives_the_reflected_samples_key_by_key(seed):
    s = generate_scenario(seed, RIGHT_HAND, SHORT)
    m = validate_scenario(mirror_scenario(s), file="mirrored")
    right, left = build_samples(s, EXACT, 0, 0), build_samples(m, EXACT, 0, 0)
    assert len(right) == len(left) > 0
    turns = 0
    for a, b in zip(right, left, strict=True):
        want = reflected_sample(a)
        assert sorted(b) == sorted(want)
        for key in want:
            np.testing.assert_allclose(b[key], want[key], atol=ATOL.get(key, 2e-4), err_msg=key)
        turns += int(a["command"]) != STRAIGHT
    assert turns > 0  # the commands' swap was exercised


def test_the_ego_drives_right_of_the_road_centre_or_left_of_it_in_a_mirrored_town():
    """With the exact navigation path (the road centre), the ego sits on the traffic side's half."""
    for style, sign in ((RIGHT_HAND, -1.0), (LEFT_HAND, 1.0)):
        samples = build_samples(generate_scenario(3, style, SHORT), EXACT, 0, 0)
        lateral = [float(s["nav_path"][0, 1]) for s in samples]  # the path start, ego frame: y > 0 left
        assert np.median(lateral) * -sign > 1.0, (style.left_hand_share, lateral)


def test_the_share_of_left_hand_towns_is_drawn_per_seed_apart_from_the_town():
    half = TownStyle(left_hand_share=0.5)
    sides = [left_hand(seed, half) for seed in range(2000)]
    assert 0.45 < np.mean(sides) < 0.55
    assert not any(left_hand(seed, RIGHT_HAND) for seed in range(200))
    assert all(left_hand(seed, LEFT_HAND) for seed in range(200))
    seed = next(i for i, side in enumerate(sides) if side)
    drawn, right = generate_scenario(seed, half, SHORT), generate_scenario(seed, RIGHT_HAND, SHORT)
    assert drawn.meta["traffic_side"] == "left"
    np.testing.assert_array_equal(drawn.ego.xy, reflect(right.ego.xy))  # the same town and drive
    with pytest.raises(ValueError, match="left_hand_share"):
        left_hand(0, TownStyle(left_hand_share=1.5))


def test_the_town_section_sets_the_share_of_every_split_and_the_world_names_its_folder(tmp_path):
    from hydra import compose, initialize_config_dir

    from ntt.data.splits import SPLITS, dataset_dir, plain_config, split_plan
    from ntt.paths import conf_dir

    paths = [f"paths.data_dir={tmp_path}", f"paths.log_dir={tmp_path}", f"paths.output_dir={tmp_path}"]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        half, right = (
            plain_config(compose(config_name="data", overrides=[*paths, *extra]).data)
            for extra in ([], ["data.town.left_hand_share=0.0"])
        )
        bad = plain_config(compose(config_name="data", overrides=[*paths, "+data.town.lanes=2"]).data)
    for split in SPLITS:
        assert split_plan(half, split).jobs[0].style.left_hand_share == 0.5
        assert split_plan(right, split).jobs[0].style.left_hand_share == 0.0
    assert split_plan(right, "test").jobs[0].style.name == "heldout"  # over the split's preset
    assert dataset_dir(half) != dataset_dir(right)  # another world, another cache folder
    with pytest.raises(ValueError, match="unknown key town.lanes"):
        split_plan(bad, "train")
