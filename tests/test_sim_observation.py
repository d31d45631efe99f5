"""The simulator's observation path: the data set's sample builder on the simulated state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synthetic import straight_road_scenario, turn_scenario

from ntt.sample.builder import build_samples
from ntt.sample.config import SampleConfig
from ntt.scenario.procedural import generate_scenario
from ntt.scenario.procedural.style import TownStyle, TrafficConfig
from ntt.sim.config import SimConfig
from ntt.sim.drivers import ExpertDriver
from ntt.sim.observation import FUTURE_KEYS, RouteObserver, route_command
from ntt.vocabulary import LEFT, STRAIGHT

INDEX, SEED = 3, 2000003


@pytest.fixture(scope="module")
def log():
    return generate_scenario(SEED, TownStyle.heldout(), TrafficConfig(duration_s=SimConfig().scenario_s))


def _observer(scn, margin: float = 20.0) -> RouteObserver:
    agents = dataclasses.replace(scn.agents, xy=scn.agents.xy.copy())
    return RouteObserver(scn, agents, SampleConfig(), INDEX, SEED, margin)


def _assert_same(sim: dict, data: dict) -> None:
    assert sim.keys() == data.keys()
    for key in data:
        if key in FUTURE_KEYS:
            continue
        assert sim[key].dtype == data[key].dtype, key
        np.testing.assert_array_equal(sim[key], data[key], err_msg=key)


def test_the_first_step_observation_is_the_data_sets_sample_key_by_key(log):
    start = SimConfig().start_step
    data = {int(s["meta"][1]): s for s in build_samples(log, SampleConfig(), INDEX, SEED)}
    obs = _observer(log)
    _assert_same(obs.observe(start), data[start])
    # the next key frame too, the navigation match carried on from the first
    _assert_same(obs.observe(start + 5), data[start + 5])


def test_the_observation_hides_the_ground_truth_future(log):
    start = SimConfig().start_step
    sample = _observer(log).observe(start)
    assert not sample["ego_future_mask"].any() and not sample["agent_future_mask"].any()
    assert not sample["ego_future"].any() and not sample["agent_future"].any()
    assert not bool(sample["turning"])


def test_the_ego_history_and_status_are_the_simulated_ones():
    scn = straight_road_scenario(T=80, ego_speed=10.0)
    obs = _observer(scn)
    step = 30
    # the simulated ego drove 1 m further each step from step 27 on, at 20 m/s, 0.5 m to the left
    for k, s in enumerate(range(27, step + 1)):
        xy = scn.ego.xy[27] + np.array([2.0 * k, 0.5])
        obs.write_ego(s, xy, 0.0, 20.0)
    sample = obs.observe(step)
    assert sample["ego_status"][0] == pytest.approx(20.0, abs=1e-4)  # (2 m / 0.1 s), the odometry
    assert sample["ego_status"][1] == pytest.approx(0.0, abs=1e-3)
    # the history key frame 0.5 s back (step 25) is the log's, 2 steps of 1 m behind step 27, while
    # the simulated ego is 3 steps of 2 m ahead of it and 0.5 m to the left
    hist = sample["ego_history"]
    np.testing.assert_allclose(hist[-1], [0.0, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(hist[-2, :2], [-(2.0 + 6.0), -0.5], atol=1e-4)
    assert scn.ego.xy[step, 1] == pytest.approx(-1.75)  # the log itself is untouched


def test_the_static_raster_margin_changes_no_covered_cell(log):
    start = SimConfig().start_step
    near, wide = _observer(log, 0.0).observe(start), _observer(log, 40.0).observe(start)
    np.testing.assert_array_equal(near["raster"], wide["raster"])


def test_the_command_comes_from_the_route():
    turn = turn_scenario(route_turns=True)
    # 10 m before the junction at 8 m/s: 24 m ahead lie 14 m of the left turn's arc (radius
    # 11.75 m, 7.4 m to the left); from 20 m before, 4 m of it (0.7 m: straight)
    origin = np.array([-20.0, -1.75])
    assert route_command(turn.route.polyline, origin - [10.0, 0.0], 0.0, 8.0) == STRAIGHT
    assert route_command(turn.route.polyline, origin, 0.0, 8.0) == LEFT
    straight = turn_scenario(route_turns=False)
    assert route_command(straight.route.polyline, origin, 0.0, 8.0) == STRAIGHT
    assert route_command(turn.route.polyline, np.array([-100.0, -1.75]), 0.0, 8.0) == STRAIGHT


def test_the_expert_plan_is_the_logged_future_seen_from_the_simulated_pose(log):
    start = SimConfig().start_step
    obs = _observer(log)
    data = {int(s["meta"][1]): s for s in build_samples(log, SampleConfig(), INDEX, SEED)}
    plan = ExpertDriver([log.ego.xy]).plan({}, start, [obs]).plan
    np.testing.assert_allclose(plan[0], data[start]["ego_future"][:, :2], atol=1e-4)
    # from a pose 1 m to the left of the log, the plan is 1 m to the right of it
    left = np.array([-np.sin(log.ego.yaw[start]), np.cos(log.ego.yaw[start])])
    obs.write_ego(start, log.ego.xy[start] + left, float(log.ego.yaw[start]), 5.0)
    shifted = ExpertDriver([log.ego.xy]).plan({}, start, [obs]).plan
    np.testing.assert_allclose(shifted[0] - plan[0], np.tile([0.0, -1.0], (6, 1)), atol=1e-4)


@pytest.mark.parametrize(
    ("field", "value"),
    [("replan_s", 0.25), ("replan_s", 1.5), ("traffic", "replay"), ("tracker", "pid"), ("num_routes", 0)],
)
def test_a_bad_sim_config_is_refused_naming_the_key(field, value):
    with pytest.raises(ValueError, match=f"sim.{field}"):
        SimConfig(**{field: value})
