"""PDM-Closed, the rule-based reference planner: its paths, IDM, scorer and choice against
hand-worked cases, its drives on hand-built roads, and its closed-loop score on real routes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synthetic import Mover, build, straight_road_scenario, turn_scenario

from ntt.sample.config import SampleConfig
from ntt.scenario.schema import MapData, Scenario, Tracks
from ntt.scenario.sources import ScenarioJob
from ntt.sim.config import SimConfig
from ntt.sim.metrics import ClosedLoopMetricConfig, score_drive
from ntt.sim.metrics.drive import Drive
from ntt.sim.observation import RouteObserver
from ntt.sim.pdm_closed import PDMClosedConfig, PDMClosedDriver
from ntt.sim.pdm_forecast import Forecast
from ntt.sim.pdm_paths import frenet, lane_sequence_path, offset_paths
from ntt.sim.pdm_proposals import unroll_idm
from ntt.sim.pdm_scorer import (
    EgoPoses,
    comfortable,
    driving_direction,
    no_at_fault_collisions,
    time_to_collision_ok,
)
from ntt.sim.pdm_scores import aggregate
from ntt.sim.routes import SimRoute
from ntt.sim.simulator import simulate
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH, OBSTACLE, VEHICLE

EAST = np.array([[-50.0, -1.75], [450.0, -1.75]])  # the eastbound lane of straight_road_scenario
METRICS = ClosedLoopMetricConfig()
START = SimConfig().start_step


def _road(agents: list[Mover]) -> Scenario:
    """The straight road with ``agents``; the ego drives east at 10 m/s from x = 0 (x = 15 at the
    first re-plan)."""
    base = straight_road_scenario(num_agents=0)
    return build(base.map, Mover(EAST, 50.0, 10.0), agents, list(range(5)), 200, "pdm")


def _without_agents(scn: Scenario, keep: list[int]) -> Scenario:
    a = scn.agents
    tracks = Tracks(
        a.xy[keep],
        a.yaw[keep],
        a.vel[keep],
        a.length[keep],
        a.width[keep],
        a.cls[keep],
        a.valid[keep],
        [a.ids[i] for i in keep],
    )
    return dataclasses.replace(scn, agents=tracks)


def _replan(scn: Scenario, step: int = START):
    obs = RouteObserver(scn, scn.agents, SampleConfig(), 0, 0, 20.0)
    return PDMClosedDriver().propose(step, [obs])


def _drive(scn: Scenario, seconds: float) -> Drive:
    """PDM-Closed through the simulator on ``scn`` (agents replaying their log)."""
    route = SimRoute(ScenarioJob("procedural", "test", 0, 0), scn, False)
    sim = SimConfig(num_routes=1, route_s=seconds, traffic="log")
    return simulate([route], PDMClosedDriver(), sim, SampleConfig(), progress=False).drives[0]


# --- paths ---------------------------------------------------------------------------------------


def test_frenet_gives_station_and_signed_offset_also_outside_the_line():
    line = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]])
    f = frenet(np.array([[3.0, 2.0], [-1.0, -1.0], [12.0, 0.5]]), line, np.array([0.0, 5.0, 10.0]))
    np.testing.assert_allclose(f.s, [3.0, -1.0, 12.0])  # extrapolated before the start, past the end
    np.testing.assert_allclose(f.d, [2.0, -1.0, 0.5])  # left positive
    np.testing.assert_allclose(f.tangent, [[1.0, 0.0]] * 3)


def test_offset_paths_shift_along_the_left_normal():
    theta = np.linspace(0.0, np.pi / 2, 91)
    arc = 10.0 * np.stack([np.sin(theta), 1.0 - np.cos(theta)], -1)  # left turn, radius 10 m, centre (0, 10)
    paths, cum = offset_paths(arc, np.array([-1.0, 1.0]))
    radius = np.linalg.norm(paths - np.array([0.0, 10.0]), axis=-1)
    np.testing.assert_allclose(radius[0], 11.0, atol=1e-3)  # right: outside the turn
    np.testing.assert_allclose(radius[1], 9.0, atol=1e-3)  # left: inside
    np.testing.assert_allclose(cum[:, -1], [11.0 * np.pi / 2, 9.0 * np.pi / 2], rtol=3e-3)  # chords


def _two_lanes() -> MapData:
    """Two parallel 200 m lanes along +x, 0 at y = 0, its left neighbour 1 at y = 3.5."""
    road = straight_road_scenario(num_agents=0).map
    lanes = [np.array([[0.0, 0.0], [200.0, 0.0]]), np.array([[0.0, 3.5], [200.0, 3.5]])]
    return dataclasses.replace(
        road,
        lanes=lanes,
        lane_width=np.full(2, 3.5),
        lane_successors=[[], []],
        lane_left=np.array([1, -1]),
        lane_right=np.array([-1, 0]),
        lane_road=np.zeros(2, int),
        lane_is_connector=np.zeros(2, bool),
    )


def test_a_lane_change_of_the_route_blends_from_the_egos_start_over_the_change_length():
    path = lane_sequence_path(_two_lanes(), [0, 1], np.array([20.0, 0.0]), 40.0)

    def y_at(x: float) -> float:
        return float(np.interp(x, path[:, 0], path[:, 1]))

    assert y_at(10.0) == 0.0 and y_at(20.0) == 0.0  # on lane 0 up to the ego
    assert y_at(40.0) == pytest.approx(1.75, abs=0.01)  # halfway: smoothstep(1/2) = 1/2
    assert y_at(30.0) == pytest.approx(3.5 * (10 / 64 - 15 / 256 + 6 / 1024), abs=0.01)  # u = 1/4
    assert y_at(60.0) == pytest.approx(3.5) and y_at(150.0) == pytest.approx(3.5)
    # starting halfway across, it goes on from there over the remaining half of the length
    path = lane_sequence_path(_two_lanes(), [0, 1], np.array([20.0, 1.75]), 40.0)
    assert np.interp(20.0, path[:, 0], path[:, 1]) == pytest.approx(1.75)
    assert np.interp(40.0, path[:, 0], path[:, 1]) == pytest.approx(3.5)


# --- IDM -----------------------------------------------------------------------------------------


def _idm_step(v: float, gap: float | None, v_lead: float = 0.0) -> float:
    """The speed after one step of one proposal (target 1.0 x 13.9 m/s on a straight path)."""
    cfg = PDMClosedConfig(speed_limit_fractions=(1.0,), lateral_offsets=(0.0,))
    shape = (1, 1, 1, 2)  # one route, path, box, two steps
    centre = np.full(shape, 100.0 if gap is None else gap + EGO_LENGTH / 2 + 1.0)
    near = centre - 1.0
    box = np.full(shape, gap is not None)
    limit = np.full((1, 1, 200), 13.9)
    _, v_out = unroll_idm(
        cfg, limit, 1.0, np.array([v]), centre, near, box, np.full((1, 1, 2), v_lead), EGO_LENGTH
    )
    return float(v_out[0, 0, 0, 1])


def test_idm_free_road_and_standing_leader_by_hand():
    # free road: a = 1.5 (1 - (10 / 13.9)^10) = 1.4443 m/s^2
    assert _idm_step(10.0, None) == pytest.approx(10.0 + 0.1 * 1.5 * (1 - (10 / 13.9) ** 10), abs=1e-9)
    assert _idm_step(10.0, None) == pytest.approx(10.1444, abs=1e-4)
    # standing leader 20 m ahead: s* = 1 + 10 x 1.5 + 10 x 10 / (2 sqrt(1.5 x 3)) = 39.57 m,
    # a = 1.5 (1 - 0.037 - (39.57 / 20)^2) = -4.43, clipped to -3 m/s^2
    assert _idm_step(10.0, 20.0) == pytest.approx(9.7)
    # a leader 50 m ahead as fast as the ego: s* = 16 m, a = 1.5 (1 - 0.0371 - 0.1024) = 1.2907
    assert _idm_step(10.0, 50.0, 10.0) == pytest.approx(
        10.0 + 0.1 * 1.5 * (1 - (10 / 13.9) ** 10 - (16 / 50) ** 2)
    )
    # at a standstill at the minimum gap it stays (never reverses)
    assert _idm_step(0.0, 0.5) == 0.0


# --- scorer --------------------------------------------------------------------------------------


def test_aggregate_masks_progress_by_the_multipliers_and_applies_making_progress():
    one = np.ones((1, 4))
    progress = np.array([[10.0, 20.0, 30.0, 3.0]])
    nc = np.array([[1.0, 1.0, 0.0, 1.0]])  # the 30 m one collides: the best is 20 m
    s = aggregate(nc, one, one, progress, one, one, 0.1, METRICS)
    # relative progress 0.5, 1, 0, 0.15 (< 0.2: no progress); total = (5 EP + 5 + 2) / 12
    np.testing.assert_allclose(s.progress, [[0.5, 1.0, 0.0, 0.15]])
    np.testing.assert_allclose(s.making_progress, [[1.0, 1.0, 0.0, 0.0]])
    np.testing.assert_allclose(s.total, [[9.5 / 12, 1.0, 0.0, 0.0]])
    # all below the threshold: every relative progress is 1
    s = aggregate(one, one, one, np.array([[0.05, 0.0, 0.02, 0.09]]), one, one, 0.1, METRICS)
    np.testing.assert_allclose(s.total, one)


def _forecast(xy: list, vel: list, cls: list, length=4.5, width=1.9, steps=50) -> Forecast:
    """Boxes at ``xy`` (A, 2) moving at ``vel`` (A, 2), heading along +x, one route, 41 + 9 steps."""
    xy, vel = np.asarray(xy, float), np.asarray(vel, float)
    t = 0.1 * np.arange(steps)
    track = xy[:, None] + vel[:, None] * t[None, :, None]
    a = len(xy)
    return Forecast(
        track[None],
        np.zeros((1, a)),
        vel[None],
        np.full((1, a), length),
        np.full((1, a), width),
        np.array([cls]),
        np.ones((1, a), bool),
        0.1,
    )


def _ego(speed: float, steps: int = 41, y: float = 0.0) -> EgoPoses:
    """The ego driving along +x from the origin at constant ``speed``."""
    x = speed * 0.1 * np.arange(steps)
    xy = np.stack([x, np.full(steps, y)], -1)
    return EgoPoses(
        xy[None, None], np.zeros((1, 1, steps)), np.full((1, 1, steps), speed), EGO_LENGTH, EGO_WIDTH
    )


def test_collisions_are_classified_as_nuplan_does():
    lateral = np.zeros((1, 1, 41), bool)
    # driving at 10 m/s into a standing car 20 m ahead: at fault, a vehicle: 0
    assert (
        no_at_fault_collisions(_ego(10.0), _forecast([[20.0, 0.0]], [[0, 0]], [VEHICLE]), lateral, METRICS)[
            0, 0
        ]
        == 0
    )
    # ... into a standing obstacle: 0.5
    fc = _forecast([[20.0, 0.0]], [[0, 0]], [OBSTACLE], 0.6, 0.6)
    assert no_at_fault_collisions(_ego(10.0), fc, lateral, METRICS)[0, 0] == 0.5
    # a faster car from behind hits the ego's rear: not at fault
    fc = _forecast([[-8.0, 0.0]], [[15.0, 0.0]], [VEHICLE])
    assert no_at_fault_collisions(_ego(5.0), fc, lateral, METRICS)[0, 0] == 1.0
    # standing still, hit: not at fault
    fc = _forecast([[10.0, 0.0]], [[-5.0, 0.0]], [VEHICLE])
    assert no_at_fault_collisions(_ego(0.0), fc, lateral, METRICS)[0, 0] == 1.0
    # a car beside the ego's rear half cutting in from the right: it touches the ego's side at
    # 0.75 s (1.125 m at 1.5 m/s), its centre 1.5 m behind the ego's (bearing 129 deg: not behind),
    # its front 1.3 m behind the ego's front edge: lateral, at fault only while spanning lanes
    fc = _forecast([[-1.5, -3.0]], [[5.0, 1.5]], [VEHICLE])
    assert no_at_fault_collisions(_ego(5.0), fc, lateral, METRICS)[0, 0] == 1.0
    assert no_at_fault_collisions(_ego(5.0), fc, ~lateral, METRICS)[0, 0] == 0.0


def test_ttc_projects_the_ego_at_constant_velocity():
    steps = (0, 3, 6, 9)
    sideways = np.zeros((1, 1, 41), bool)
    # a car standing 30 m ahead (bumper gap 25.7 m): at 10 m/s the projected ego reaches it
    fc = _forecast([[30.0, 0.0]], [[0, 0]], [VEHICLE])
    assert time_to_collision_ok(_ego(10.0), fc, sideways, steps, METRICS)[0, 0] == 0.0
    # a car ahead driving away as fast as the ego: no TTC violation
    fc = _forecast([[8.0, 0.0]], [[10.0, 0.0]], [VEHICLE])
    assert time_to_collision_ok(_ego(10.0), fc, sideways, steps, METRICS)[0, 0] == 1.0
    # a car overtaking in the next lane (3.5 m): no overlap at all
    fc = _forecast([[-10.0, 3.5]], [[15.0, 0.0]], [VEHICLE])
    assert time_to_collision_ok(_ego(10.0), fc, sideways, steps, METRICS)[0, 0] == 1.0


def test_comfort_and_driving_direction_by_hand():
    t = 0.1 * np.arange(41)
    assert comfortable(np.full(41, 10.0), np.zeros(41), 0.1, METRICS) == 1.0
    braking = np.maximum(10.0 - 6.0 * t, 0.0)  # -6 m/s^2 < -4.05
    assert comfortable(braking, np.zeros(41), 0.1, METRICS) == 0.0
    turning = 0.3 * t  # 0.3 rad/s at 10 m/s: lateral 3 m/s^2, inside 4.89
    assert comfortable(np.full(41, 10.0), turning, 0.1, METRICS) == 1.0
    assert comfortable(np.full(41, 20.0), turning, 0.1, METRICS) == 0.0  # 6 m/s^2
    xy = np.stack([np.arange(11.0), np.zeros(11)], -1)  # 1 m per pose
    oncoming = np.zeros((3, 11), bool)
    oncoming[0, 2:4] = True  # 2 poses against the traffic: 2 m -> 0.5
    oncoming[1, 1:8] = True  # 7 m -> 0
    oncoming[2, [1, 3, 5]] = True  # three separate metres -> 1
    np.testing.assert_allclose(
        driving_direction(np.broadcast_to(xy, (3, 11, 2)), oncoming, METRICS), [0.5, 0.0, 1.0]
    )


# --- config --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("lateral_offsets", ()),
        ("speed_limit_fractions", (0.5, 0.0)),
        ("speed_limit_fractions", ()),
        ("speed_limit", -1.0),
        ("horizon_s", 2.0),
        ("area_stride", 0),
    ],
)
def test_a_bad_config_names_its_field(field, value):
    with pytest.raises(ValueError, match=field):
        PDMClosedConfig(**{field: value})


# --- drives on hand-built roads ------------------------------------------------------------------


def test_on_an_empty_road_it_drives_the_centerline_up_to_the_top_target_speed():
    res = _replan(_road([]))
    assert res.best[0] == 9  # centerline (offset index 1 of 3) x fraction 1.0 (index 4 of 5)
    plan = res.plan[0]
    np.testing.assert_allclose(plan[:, 1], 0.0, atol=1e-6)  # along the lane
    # the IDM's Euler steps from 10 m/s: x(0.5 s) = 0.1 (v_0 + ... + v_4)
    v, x = 10.0, 0.0
    for _ in range(5):
        x, v = x + 0.1 * v, v + 0.1 * 1.5 * (1 - (v / 13.9) ** 10)
    assert plan[0, 0] == pytest.approx(x, abs=1e-6)
    assert (np.diff(plan[:, 0]) > 5.0).all()  # accelerating beyond 10 m/s x 0.5 s
    d = _drive(_road([]), 10.0)
    assert np.abs(d.ego_xy[:, 1] + 1.75).max() < 0.05
    assert d.ego_speed[-1] == pytest.approx(13.9, abs=0.1) and d.ego_speed.max() < 13.95


def test_it_stops_behind_a_standing_car_at_about_the_minimum_gap():
    scn = _road([Mover(EAST, 105.0, 0.0)])  # centre x = 55, rear at 52.75
    d = _drive(scn, 12.0)
    row = score_drive(d)
    assert row["collisions_all"] == 0
    assert d.ego_speed[-1] < 0.05
    gap = (55.0 - 4.5 / 2) - (d.ego_xy[-1, 0] + EGO_LENGTH / 2)
    assert 0.3 < gap < 1.5  # the IDM's 1 m, less what the tracker overshoots


def test_it_passes_an_obstacle_right_of_the_centerline_on_the_left_offset():
    # a 0.6 m box 1 m right of the lane centre, 40 m ahead: in the corridor of the centerline
    # (1 < 0.925 + 0.3) and of the -1 m path, clear of the +1 m path (2 > 1.225)
    obstacle = Mover(np.array([[55.0, -2.75], [56.0, -2.75]]), 0.0, 0.0, 0.6, 0.6, OBSTACLE)
    scn = _road([obstacle])
    res = _replan(scn)
    assert res.best[0] == 14  # offset +1 m x fraction 1.0
    s = res.scores
    assert s.progress[0, 14] == 1.0 and s.progress[0, 9] < 0.9  # the centerline's brakes for it
    d = _drive(scn, 8.0)
    assert score_drive(d)["collisions_all"] == 0
    assert d.ego_xy[-1, 0] > 60.0 and d.ego_xy[:, 1].max() > -1.0  # passed it on the left


@pytest.mark.parametrize("turns", [True, False])
def test_it_follows_the_route_through_a_junction(turns):
    scn = _without_agents(turn_scenario(route_turns=turns, T=260), [0, 1])  # no pedestrian
    d = _drive(scn, 16.0)
    assert score_drive(d)["collisions_all"] == 0
    x, y = d.ego_xy[-1]
    if turns:  # on lane 2, northbound at x = 1.75
        assert abs(x - 1.75) < 0.3 and y > 40.0 and abs(d.ego_yaw[-1] - np.pi / 2) < 0.05
    else:  # on lane 4, eastbound at y = -1.75, behind the car parked at x = 40
        assert 10.0 < x < 40.0 - 2.25 - EGO_LENGTH / 2 and abs(y + 1.75) < 0.5


# --- real routes ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_on_real_routes_it_scores_well_above_constant_velocity_without_at_fault_collisions():
    """Measured: PDM-Closed CLS 1.00 on both routes (no collision, EP 1); constant velocity 0.00 on
    both (it leaves the drivable area)."""
    import hydra
    from hydra import compose, initialize_config_dir

    from ntt.data.splits import sample_config
    from ntt.evaluation.loading import planner_config
    from ntt.lit.config import conf_dir, plain
    from ntt.sim.drivers import RulePlanner
    from ntt.sim.routes import make_routes

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        data = plain(compose("train", overrides=["paths.output_dir=/tmp/ntt-sim"]).data)
    sim = SimConfig(num_routes=2, traffic="reactive")
    routes = make_routes(data, sim)
    const_vel = RulePlanner(hydra.utils.instantiate(planner_config("const_vel")), "const_vel")
    rows = {}
    for driver in (PDMClosedDriver(), const_vel):
        out = simulate(routes, driver, sim, sample_config(data), progress=False)
        rows[driver.name] = [score_drive(d) for d in out.drives]
    pdm, cv = rows["pdm_closed"], rows["const_vel"]
    assert all(r["collisions"] == 0 for r in pdm)
    assert np.mean([r["cls"] for r in pdm]) > np.mean([r["cls"] for r in cv]) + 0.3
    assert min(r["ego_progress"] for r in pdm) > 0.9
