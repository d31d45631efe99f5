"""build_samples: the Sample contract, key frames, ego and agent quantities in the ego frame."""

import numpy as np
import pytest
from synthetic import DT, Mover, _seg, build, straight_road_scenario, turn_scenario

from ntt.sample.builder import build_samples, ego_status
from ntt.sample.config import SampleConfig
from ntt.scenario.errors import DataError
from ntt.vocabulary import PEDESTRIAN, ROUTE_SOURCES

CONTRACT = {  # key: (shape with -1 for M / A, dtype), docs/architecture.md
    "map_points": ((-1, 20, 2), np.float32),
    "map_class": ((-1,), np.int64),
    "agent_box": ((-2, 5), np.float32),
    "agent_vel": ((-2, 2), np.float32),
    "agent_class": ((-2,), np.int64),
    "agent_future": ((-2, 6, 3), np.float32),
    "agent_future_mask": ((-2, 6), np.bool_),
    "ego_history": ((4, 3), np.float32),
    "ego_history_mask": ((4,), np.bool_),
    "ego_future": ((6, 3), np.float32),
    "ego_future_mask": ((6,), np.bool_),
    "ego_status": ((3,), np.float32),
    "command": ((), np.int64),
    "turning": ((), np.bool_),
    "nav_path": ((11, 2), np.float32),
    "nav_error": ((3,), np.float32),
    "route_source": ((), np.int64),
    "raster": ((8, 120, 60), np.uint8),
    "ego_size": ((2,), np.float32),
    "meta": ((2,), np.int64),
    "decision": ((), np.bool_),
    "exit_nav": ((-3, 11, 2), np.float32),
    "exit_lanes": ((-4, 20, 2), np.float32),
    "exit_lane_exit": ((-4,), np.int64),
}


def test_every_sample_follows_the_contract():
    samples = build_samples(turn_scenario(), SampleConfig(), scenario_index=7, seed=1)
    assert len(samples) == 31  # t0 = 15, 20, .., 165 of 200 steps: 3 key frames back, 6 ahead
    assert [int(s["meta"][1]) for s in samples] == list(range(15, 170, 5))
    for s in samples:
        assert set(s) == set(CONTRACT)
        sizes = {-1: len(s["map_class"]), -2: len(s["agent_class"]), -3: len(s["exit_nav"])}
        sizes[-4] = len(s["exit_lane_exit"])
        for key, (shape, dtype) in CONTRACT.items():
            assert s[key].dtype == dtype, key
            assert s[key].shape == tuple(sizes.get(d, d) for d in shape), key
        assert s["meta"][0] == 7 and s["ego_future_mask"].all() and s["ego_history_mask"].all()
        assert ROUTE_SOURCES[int(s["route_source"])] == "planned"  # a hand-made scenario's default
        np.testing.assert_array_equal(s["ego_history"][-1], 0.0)
        np.testing.assert_allclose(s["ego_size"], [4.084, 1.85])


def test_key_frame_stride_must_match_half_a_second():
    scn = straight_road_scenario()
    scn.meta["keyframe_stride"] = 4
    with pytest.raises(DataError, match=r"synthetic/straight \[scene straight\]: keyframe_stride 4"):
        build_samples(scn, SampleConfig())
    scn.meta["keyframe_stride"], scn.dt = 1, 0.5  # 2 Hz sources: every step is a key frame
    assert [int(s["meta"][1]) for s in build_samples(scn, SampleConfig())] == list(range(3, 194))
    padded = build_samples(scn, SampleConfig(pad_history=True))
    assert [int(s["meta"][1]) for s in padded] == list(range(0, 194))
    assert [s["ego_history_mask"].tolist() for s in padded[:4]] == [
        [False, False, False, True],
        [False, False, True, True],
        [False, True, True, True],
        [True, True, True, True],
    ]
    with pytest.raises(ValueError, match="seed"):
        build_samples(straight_road_scenario(), SampleConfig(), seed=-1)


def test_ego_history_future_and_status_on_the_straight_road():
    s = build_samples(straight_road_scenario(), SampleConfig())[0]  # 10 m/s east
    np.testing.assert_allclose(
        s["ego_future"], np.column_stack([np.arange(1, 7) * 5.0, np.zeros((6, 2))]), atol=1e-5
    )
    np.testing.assert_allclose(s["ego_history"][:, 0], [-15, -10, -5, 0], atol=1e-5)
    np.testing.assert_allclose(s["ego_status"], [10.0, 0.0, 0.0], atol=1e-4)
    assert s["command"] == 2 and not s["turning"]


def test_ego_status_backward_differences_hand_worked():
    t = np.arange(40) * DT
    a, w = 2.0, 0.1  # constant acceleration from rest along x, constant yaw rate
    scn = straight_road_scenario(T=40)
    scn.ego.xy = np.column_stack([0.5 * a * t**2, np.zeros(40)])
    scn.ego.yaw = w * t
    s = 20
    status = ego_status(scn.ego, s, DT)
    v = a * (t[s] - DT / 2) * np.cos(w * t[s])  # mean speed over the last step, along the heading at t0
    v_prev = a * (t[s - 1] - DT / 2) * np.cos(w * t[s - 1])
    np.testing.assert_allclose(status, [v, (v - v_prev) / DT, w], rtol=1e-5)


def test_ego_status_fit_is_exact_under_constant_acceleration_and_steadier_under_noise():
    t = np.arange(40) * DT
    a, w, v0 = 2.0, 0.1, 3.0  # along x from 3 m/s at 2 m/s^2; the yaw turns at 0.1 rad/s
    scn = straight_road_scenario(T=40)
    scn.ego.xy = np.column_stack([v0 * t + 0.5 * a * t**2, np.zeros(40)])
    scn.ego.yaw = w * t
    s = 20
    heading = np.cos(w * t[s])  # the velocity and acceleration point along x; the status projects them
    status = ego_status(scn.ego, s, DT, window_s=1.0)
    np.testing.assert_allclose(status, [(v0 + a * t[s]) * heading, a * heading, w], rtol=1e-5)
    # 5 cm of position noise: two-step differences swing the acceleration by metres per s^2, the fit does not
    rng = np.random.default_rng(0)
    errors = {0.0: [], 1.0: []}
    for _ in range(50):
        scn.ego.xy = np.column_stack([v0 * t + 0.5 * a * t**2, np.zeros(40)]) + rng.normal(0, 0.05, (40, 2))
        for window in errors:
            errors[window].append(ego_status(scn.ego, s, DT, window)[1] - a * heading)
    assert np.std(errors[0.0]) > 5.0 and np.std(errors[1.0]) < 1.0
    with pytest.raises(ValueError, match="status_window_s"):
        SampleConfig(status_window_s=-1.0)


def test_ego_status_at_the_first_steps_uses_the_past_that_exists():
    t = np.arange(40) * DT
    scn = straight_road_scenario(T=40)
    scn.ego.xy = np.column_stack([3.0 * t + t**2, np.zeros(40)])  # 3 m/s, accelerating at 2 m/s^2
    scn.ego.yaw = 0.1 * t
    for window in (0.0, 1.0):
        np.testing.assert_array_equal(ego_status(scn.ego, 0, DT, window), [0.0, 0.0, 0.0])
        v = (scn.ego.xy[1, 0] - scn.ego.xy[0, 0]) * np.cos(scn.ego.yaw[1]) / DT  # one step, along the heading
        np.testing.assert_allclose(ego_status(scn.ego, 1, DT, window), [v, 0.0, 0.1], rtol=1e-5)


def test_a_measured_ego_status_is_the_samples_status():
    scn = straight_road_scenario()
    steps = np.arange(scn.num_steps)
    # hand-made, unlike the 10 m/s, unaccelerated, straight track's estimate
    scn.ego.status = np.column_stack([20.0 + 0.01 * steps, -0.5 + 0.002 * steps, 0.001 * steps])
    samples = build_samples(scn, SampleConfig())
    assert len(samples) > 0
    for s in samples:
        np.testing.assert_array_equal(s["ego_status"], scn.ego.status[int(s["meta"][1])].astype(np.float32))
        assert s["ego_status"].dtype == np.float32


def test_padded_history_adds_the_first_key_frames_and_changes_no_other_sample():
    """A 10 s scenario (101 steps, 21 key frames): with pad_history the t0 start at step 0; the
    history frames before step 0 repeat it; the other samples are the unpadded ones."""
    scn = straight_road_scenario(T=101)  # 10 m/s along x: the key frames are 5 m apart
    plain = build_samples(scn, SampleConfig(), seed=1)
    padded = build_samples(scn, SampleConfig(pad_history=True), seed=1)  # (seed 0 misses the car at step 0)
    assert [int(s["meta"][1]) for s in plain] == list(range(15, 71, 5))
    assert [int(s["meta"][1]) for s in padded] == list(range(0, 71, 5))
    assert len(padded) == 21 - 6
    masks = [[False, False, False, True], [False, False, True, True], [False, True, True, True]]
    history_x = [[0, 0, 0, 0], [-5, -5, -5, 0], [-10, -10, -5, 0]]  # step 0 is 0, 5, 10 m behind t0
    for s, mask, x in zip(padded[:3], masks, history_x, strict=True):
        np.testing.assert_array_equal(s["ego_history_mask"], mask)
        np.testing.assert_allclose(s["ego_history"][:, 0], x, atol=1e-5)
        np.testing.assert_allclose(s["ego_history"][:, 1:], 0.0, atol=1e-5)
        first = mask.index(True)  # the frame of step 0; padded frames are copies of it, sensor noise included
        agents = s["raster"][4:]
        assert agents[first].any()
        for j in range(first):
            np.testing.assert_array_equal(agents[j], agents[first])
    assert not (padded[1]["raster"][4 + 2] == padded[1]["raster"][4 + 3]).all()  # the real frames move
    np.testing.assert_array_equal(padded[0]["ego_status"], 0.0)  # no past at step 0 (the estimate)
    for a, b in zip(plain, padded[3:], strict=True):
        assert sorted(a) == sorted(b) and b["ego_history_mask"].all()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_agents_in_range_at_t0_only_and_never_the_ego():
    base = straight_road_scenario(num_agents=0)
    e_path = base.ego.xy[[0, -1]]

    def lateral(dy: float) -> np.ndarray:
        return _seg((-50, dy), (450, dy))

    agents = [
        Mover(e_path, 29.0, 10.0),  # 29 m ahead: in
        Mover(e_path, 31.0, 10.0),  # 31 m ahead: out
        Mover(lateral(14.5), 0.0, 10.0, cls=PEDESTRIAN),  # 50 m behind the ego start, 14.5 m left
        Mover(lateral(-1.75 - 15.5), 50.0, 10.0),  # 15.5 m right: out
        Mover(e_path, 0.0, 10.0, 4.084, 1.85),  # the ego itself, as some sources list it
        Mover(lateral(-1.75 + 14.5), 50.0, 10.0, cls=PEDESTRIAN),  # 14.5 m left: in
    ]
    scn = build(base.map, Mover(e_path, 0.0, 10.0), agents, [0, 1, 2, 3, 4], 200, "range")
    for s in build_samples(scn, SampleConfig()):
        np.testing.assert_allclose(s["agent_box"][:, :2], [[29.0, 0.0], [0.0, 14.5]], atol=1e-4)
        np.testing.assert_array_equal(s["agent_class"], [0, PEDESTRIAN])
        np.testing.assert_allclose(s["agent_vel"], [[10.0, 0.0], [10.0, 0.0]], atol=1e-4)


def test_agent_future_is_the_hand_computed_transform():
    scn = turn_scenario()
    k = np.arange(scn.num_steps)
    scn.agents.xy[0] = np.column_stack([-5.0 + 0.2 * k / 10, 8.0 - 0.1 * k / 10])  # a hand-made track
    scn.agents.yaw[0] = 0.3 + 0.01 * k
    scn.agents.valid[0, 115] = False  # one future step missing
    t0 = 95
    (s,) = [s for s in build_samples(scn, SampleConfig()) if s["meta"][1] == t0]
    ox, oy = scn.ego.xy[t0]
    c, sn = np.cos(scn.ego.yaw[t0]), np.sin(scn.ego.yaw[t0])
    assert 0.2 < scn.ego.yaw[t0] < 1.2  # in the turn: the rotation matters

    def ego_frame(gx: float, gy: float) -> tuple[float, float]:
        return c * (gx - ox) + sn * (gy - oy), -sn * (gx - ox) + c * (gy - oy)

    dist = np.linalg.norm(s["agent_box"][:, :2] - ego_frame(-5.0 + 0.02 * t0, 8.0 - 0.01 * t0), axis=1)
    row = int(np.argmin(dist))
    assert dist[row] < 1e-4
    for j in range(6):
        t = t0 + 5 * (j + 1)
        gx, gy = -5.0 + 0.02 * t, 8.0 - 0.01 * t
        x, y = ego_frame(gx, gy)
        dyaw = 0.3 + 0.01 * t - scn.ego.yaw[t0]
        if t == 115:
            assert not s["agent_future_mask"][row, j]
            np.testing.assert_array_equal(s["agent_future"][row, j], 0.0)
        else:
            assert s["agent_future_mask"][row, j]
            np.testing.assert_allclose(s["agent_future"][row, j], [x, y, dyaw], atol=1e-4)


def test_turning_samples_get_the_left_command():
    samples = build_samples(turn_scenario(), SampleConfig())
    commands = [int(s["command"]) for s in samples]
    assert commands[0] == 2 and 1 in commands and 0 not in commands
    for s in samples:
        assert s["turning"] == (np.abs(s["ego_future"][:, 1]).max() > 2.0)


@pytest.mark.parametrize("compensated", [True, False])
def test_history_frames_drawn_motion_compensated_or_in_their_own_ego_frame(compensated):
    """A parked car 10 m ahead of the ego at t0 (ego at 10 m/s): motion-compensated, all four
    history channels put it on the same rows; uncompensated, the t0 - 1.5 s channel shows it 15 m
    (30 rows of 0.5 m) further ahead, as the sensor saw it then."""
    from ntt.sample.config import RasterConfig

    scn = straight_road_scenario(num_agents=4)
    scn.agents.xy[3, :, 0] = 40.0  # the parked car: x = 40 m, in the ego lane's neighbourhood
    scn.agents.valid[:3] = False  # nothing else
    cfg = SampleConfig(raster=RasterConfig(noise=False, motion_compensated=compensated))
    sample = next(s for s in build_samples(scn, cfg) if s["meta"][1] == 30)  # ego at x = 30
    rows = [np.flatnonzero(sample["raster"][4 + k].any(axis=1)).mean() for k in range(4)]
    assert rows[3] == pytest.approx((30.0 - 10.0) / 0.5 - 0.5, abs=1.0)  # t0: 10 m ahead
    shift = rows[3] - rows[0]
    assert shift == pytest.approx(0.0 if compensated else 30.0, abs=1.0)
