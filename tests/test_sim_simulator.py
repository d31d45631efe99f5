"""The closed-loop simulator end to end: the expert through the tracker scores at the top, a
stopped ego is not run over by reactive traffic, and the CLI writes its tables."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from ntt.cli.sim import route_plans, run
from ntt.data.splits import sample_config
from ntt.lit.config import conf_dir, plain
from ntt.model.planner.nav_follow import NavFollowPlanner
from ntt.planning.nav_perturb import NavPerturbation
from ntt.sim.config import SimConfig
from ntt.sim.drivers import ExpertDriver, Plans, RulePlanner
from ntt.sim.metrics import score_drive
from ntt.sim.routes import make_routes
from ntt.sim.simulator import simulate


def _compose(*overrides: str, out=None):
    """conf/simulate.yaml writing to ``out`` (None: conf/train.yaml)."""
    root = [f"paths.output_dir={out or '/tmp/ntt-sim'}"]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("simulate" if out else "train", overrides=[*root, *overrides])


@pytest.fixture(scope="module")
def data_cfg() -> dict:
    return plain(_compose().data)


class Stand:
    """Plans to stay where it is (every waypoint at the origin)."""

    name = "stand"

    def plan(self, batch, step, observers) -> Plans:
        return Plans(np.zeros((len(observers), 6, 2), np.float32))


def _drive(data_cfg, driver_of, **sim):
    cfg = SimConfig(**sim)
    routes = make_routes(data_cfg, cfg)
    return routes, simulate(routes, driver_of(routes), cfg, sample_config(data_cfg), progress=False)


def _expert(routes):
    return ExpertDriver([r.log.ego.xy for r in routes])


@pytest.mark.parametrize("traffic", ["log", "reactive"])
def test_the_expert_driven_through_the_tracker_scores_at_the_top(data_cfg, traffic):
    routes, out = _drive(data_cfg, _expert, num_routes=3, traffic=traffic)
    rows = [score_drive(d) for d in out.drives]
    assert all(r["collisions"] == 0 and r["drivable_area_compliance"] == 1 for r in rows)
    assert min(r["cls"] for r in rows) > 0.95 and min(r["ego_progress"] for r in rows) > 0.95
    for d in out.drives:  # near its log (the LQR stops up to 1.9 m past a stop point), at its pace
        assert np.linalg.norm(d.ego_xy - d.expert_xy, axis=1).max() < 2.5
    assert any(r.turns for r in routes)


def test_the_perfect_tracker_replays_the_expert_onto_its_log(data_cfg):
    _, out = _drive(data_cfg, _expert, num_routes=2, traffic="log", tracker="perfect", route_s=5.0)
    for d in out.drives:
        np.testing.assert_allclose(d.ego_xy, d.expert_xy, atol=0.05)


def test_a_stopping_ego_stops_and_reactive_traffic_does_not_run_it_over(data_cfg):
    # route 0: a vehicle follows the ego; in log mode it drives through the stopped ego
    logged = score_drive(_drive(data_cfg, lambda r: Stand(), num_routes=1, traffic="log")[1].drives[0])
    assert logged["collisions_all"] >= 1 and logged["collisions"] == 0  # hit from behind: not at fault
    routes, out = _drive(data_cfg, lambda r: Stand(), num_routes=1, traffic="reactive")
    row, d = score_drive(out.drives[0]), out.drives[0]
    assert row["collisions_all"] == 0
    v0 = float(np.linalg.norm(routes[0].log.ego.vel[SimConfig().start_step]))
    stopped = np.flatnonzero(d.ego_speed < 0.05)
    assert len(stopped) and d.ego_speed[stopped[0] :].max() < 0.05  # it stops and stays
    assert row["ego_progress_m"] < 2.0 * v0  # within 2 s of its start speed
    assert row["ego_progress"] < 0.5 and row["cls"] < 0.6  # the expert: 42 m, EP 1, CLS 1


def test_ntt_sim_writes_routes_metrics_and_results(tmp_path):
    small = ["sim.num_routes=2", "sim.route_s=3", "progress=false", "animate=1"]
    cfg = _compose("planner=nav_follow", *small, out=tmp_path)
    metrics = run(cfg)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["routes"] == 2 and saved["cls"] == pytest.approx(metrics["cls"])
    assert 0.0 <= saved["cls"] <= 1.0 and "pdms_std" in saved
    rows = (tmp_path / "routes.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith("route,seed,turns,")
    assert "| nav_follow |" in (tmp_path / "metrics.md").read_text()
    assert "nav_follow" in (tmp_path / "results.csv").read_text()
    routes = list(csv.DictReader((tmp_path / "routes.csv").open()))
    worst = min(routes, key=lambda r: (float(r["cls"]), float(r["pdms"])))["route"]
    assert [p.name for p in tmp_path.glob("*.gif")] == [f"worst0_route{worst}.gif"]


def test_ntt_sim_drives_a_trained_checkpoint(tmp_path, e2e_ckpt):
    small = ["sim.num_routes=2", "sim.route_s=2", "progress=false"]
    cfg = _compose(f"ckpt_path={e2e_ckpt}", *small, out=tmp_path)
    metrics = run(cfg)
    assert len(list(tmp_path.glob("worst*_route*.gif"))) == 2  # animate: 3 of 2 routes
    assert metrics["routes"] == 2 and np.isfinite(metrics["cls"]) and metrics["planner_s"] > 0


def test_a_learnt_planner_without_a_checkpoint_is_refused(tmp_path):
    with pytest.raises(ValueError, match="planner=ntt needs a checkpoint"):
        run(_compose("planner=ntt", out=tmp_path))


def test_the_animated_plans_take_candidate_sets_of_any_size(data_cfg):
    _, out = _drive(data_cfg, _expert, num_routes=1, traffic="log", route_s=1.0)
    plan = np.tile(np.array([[1.0, 0.0]]), (1, 6, 1))
    made = []
    for n in (3, 5):  # the decoded centerlines give another number of candidates each re-plan
        cand = np.arange(2 * n, dtype=np.float32).reshape(1, n, 2)
        mask = np.arange(n)[None] < n - 1  # the last one padded
        made.append(Plans(plan, cand, mask, cand[:, 0]))
    out.plans = made
    plans = route_plans(out, 0, 5)
    assert [len(p.candidates) for p in plans] == [2, 4] and plans[1].step == 5
    d = out.drives[0]
    heading = np.array([np.cos(d.ego_yaw[5]), np.sin(d.ego_yaw[5])])
    np.testing.assert_allclose(plans[1].xy[0], d.ego_xy[5] + heading, atol=1e-9)  # 1 m ahead, global


class Recorder:
    """Stands still and keeps the navigation paths it was given."""

    name = "recorder"

    def __init__(self):
        self.paths = []

    def plan(self, batch, step, observers) -> Plans:
        self.paths.append(batch["nav_path"].numpy().copy())
        return Stand().plan(batch, step, observers)


def test_a_navigation_error_is_drawn_once_per_route(data_cfg):
    runs = {}
    for lateral in (0.0, 5.0):
        rec = Recorder()
        cfg = SimConfig(num_routes=4, route_s=2.0)
        routes = make_routes(data_cfg, cfg)
        simulate(
            routes, rec, cfg, sample_config(data_cfg), progress=False, perturbation=NavPerturbation(lateral)
        )
        runs[lateral] = np.stack(rec.paths)  # (re-plans, R, m + 1, 2)
    shift = runs[5.0] - runs[0.0]
    side = np.sign(shift[:, :, 0, 1])  # the first point's shift: to the left (+) or right of the ego
    np.testing.assert_allclose(np.linalg.norm(shift[:, :, 0], axis=-1), 5.0, atol=0.5)
    assert (side == side[:1]).all()  # the same side at every re-plan
    assert len(np.unique(side[0])) == 2  # and not the same for every route


def test_the_exit_swap_leads_a_path_follower_through_another_exit(data_cfg):
    cfg = SimConfig(num_routes=4)
    routes = make_routes(data_cfg, cfg)
    follower = RulePlanner(NavFollowPlanner(), "nav_follow")  # the navigation path's shape, no scene
    swap = NavPerturbation(exit_swap=True)
    out = simulate(routes, follower, cfg, sample_config(data_cfg), progress=False, perturbation=swap)
    assert all(out.swapped)  # every route has a junction ahead with another exit
    assert sum(score_drive(d)["wrong_exit"] for d in out.drives) >= 3  # it leaves the route there
    clean = simulate(routes, follower, cfg, sample_config(data_cfg), progress=False)
    assert sum(score_drive(d)["wrong_exit"] for d in clean.drives) == 0
    expert = simulate(
        routes, _expert(routes), cfg, sample_config(data_cfg), progress=False, perturbation=swap
    )
    assert sum(score_drive(d)["wrong_exit"] for d in expert.drives) == 0  # it reads no path
