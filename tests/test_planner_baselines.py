"""The baseline planners (constant velocity, navigation following, AD-MLP): hand-worked plans,
gradients and inputs, their Hydra configs, and a parameter-free planner inside NTTLitModule
(validation, a perception checkpoint with the planner swapped in, the training check)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from fake_batch import fake_batch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from lightning.pytorch import Trainer
from planner_scene import fake_scene
from tiny_run import TINY_DATA, TINY_MODEL
from torch.utils.data import DataLoader

from ntt.evaluation.loading import load_module
from ntt.lit.config import adapt_to_planner, check_config, conf_dir
from ntt.lit.module import NTTLitModule
from ntt.losses.planning_loss import PlanRegressionLoss
from ntt.model.planner import ConstVelPlanner, EgoMLPPlanner, NavFollowPlanner, nav_follow_plan
from ntt.planning import constant_velocity_plan

CONF = conf_dir()
BASELINES = {"const_vel": ConstVelPlanner, "nav_follow": NavFollowPlanner, "ego_mlp": EgoMLPPlanner}


def history(step: tuple[float, float]) -> torch.Tensor:
    """(1, 4, 3) ego history whose last displacement (t0 - 0.5 s -> t0) is ``step`` (m)."""
    h = torch.zeros(1, 4, 3)
    h[0, :3, :2] = -torch.tensor(step) * torch.tensor([[3.0], [2.0], [1.0]])
    return h


def test_const_vel_planner_is_constant_velocity_plan():
    batch = fake_batch(B=3, seed=2)
    batch["ego_history"][:, :3, :2] += torch.randn(3, 3, 2)  # some turning, some lateral motion
    planner = ConstVelPlanner()
    plan = planner(fake_scene(B=3), batch)["plan"]
    assert torch.equal(plan, constant_velocity_plan(batch["ego_history"]))
    assert plan.shape == (3, 6, 2) and not list(planner.parameters())


def test_nav_follow_straight_path():
    # path y = 1 from x = -1 at 5 m spacing; the ego origin projects at arc length 1 (x = 0);
    # speed |(1.5, 2)| / 0.5 s = 5 m/s (the direction of the past motion does not matter)
    path = torch.stack([torch.arange(11.0) * 5 - 1, torch.ones(11)], -1)[None]
    plan = nav_follow_plan(path, history((1.5, 2.0)), keep_offset=False)
    expected = torch.stack([2.5 * torch.arange(1.0, 7.0), torch.ones(6)], -1)  # s = 1 + 2.5 k
    torch.testing.assert_close(plan[0], expected)


def test_nav_follow_l_path_corner_and_extrapolation():
    # 10 m along y = -1, then a left corner at (8, -1) and 10 m up; the ego projects at (0, -1),
    # arc length 2; speed 8 m/s: s = 2 + 4 k = 6, 10, 14, 18, 22, 26 (path length 20)
    path = torch.tensor([[[-2.0, -1.0], [3.0, -1.0], [8.0, -1.0], [8.0, 4.0], [8.0, 9.0]]])
    plan = nav_follow_plan(path, history((4.0, 0.0)), keep_offset=False)
    expected = [[4, -1], [8, -1], [8, 3], [8, 7], [8, 11], [8, 15]]  # 11, 15: past the end, straight on
    torch.testing.assert_close(plan[0], torch.tensor(expected, dtype=torch.float32))
    # vectorised: one batch gives each sample's own plan
    straight = torch.stack([torch.arange(5.0) * 5 - 1, torch.ones(5)], -1)[None]
    both = nav_follow_plan(
        torch.cat([path, straight]), torch.cat([history((4.0, 0.0)), history((0.0, 2.5))]), keep_offset=False
    )
    torch.testing.assert_close(both[0], plan[0])
    torch.testing.assert_close(both[1], nav_follow_plan(straight, history((0.0, 2.5)), keep_offset=False)[0])
    # standing still: every waypoint at the projection of the ego
    torch.testing.assert_close(
        nav_follow_plan(path, torch.zeros(1, 4, 3), keep_offset=False)[0], torch.tensor([[0.0, -1.0]] * 6)
    )


def test_nav_follow_keeps_the_lateral_offset_along_the_path_shape():
    # straight path y = 1: the ego (1 m right of it) drives parallel at y = 0
    path = torch.stack([torch.arange(11.0) * 5 - 1, torch.ones(11)], -1)[None]
    plan = nav_follow_plan(path, history((1.5, 2.0)))
    torch.testing.assert_close(plan[0], torch.stack([2.5 * torch.arange(1.0, 7.0), torch.zeros(6)], -1))
    # the L path y = -1 then up x = 8: the ego is 1 m left of it (d = +1), so it turns 1 m inside:
    # s = 6 -> (4, 0); s = 10 at the corner, normal (-1, 1)/sqrt2; then x = 8 - 1 = 7 going up
    path = torch.tensor([[[-2.0, -1.0], [3.0, -1.0], [8.0, -1.0], [8.0, 4.0], [8.0, 9.0]]])
    plan = nav_follow_plan(path, history((4.0, 0.0)))
    r = 0.5**0.5
    expected = [[4, 0], [8 - r, -1 + r], [7, 3], [7, 7], [7, 11], [7, 15]]
    torch.testing.assert_close(plan[0], torch.tensor(expected, dtype=torch.float32))


def test_nav_follow_planner_reads_the_path_and_ignores_the_scene():
    batch = fake_batch(B=2, seed=1)
    planner = NavFollowPlanner()
    plan = planner(fake_scene(B=2, seed=0), batch)["plan"]
    torch.testing.assert_close(plan, nav_follow_plan(batch["nav_path"], batch["ego_history"]))
    assert torch.equal(planner({}, batch)["plan"], plan) and not list(planner.parameters())


@pytest.mark.parametrize("use_ego_status", [True, False])
def test_ego_mlp_shape_gradients_and_inputs(use_ego_status):
    torch.manual_seed(0)
    planner = EgoMLPPlanner(hidden_dim=32, num_layers=3, use_ego_status=use_ego_status).train()
    batch = fake_batch(B=3, seed=0)
    out = planner(fake_scene(B=3, D=32), batch)
    assert out["plan"].shape == (3, 6, 2) and torch.isfinite(out["plan"]).all()
    PlanRegressionLoss()(out, batch)["plan_reg"].backward()
    missing = [n for n, p in planner.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert not missing, missing
    planner.eval()
    plan = planner(fake_scene(B=3, D=32, seed=0), batch)["plan"]
    # the scene and the navigation path are not read
    other = dict(batch, nav_path=batch["nav_path"] + 5.0)
    assert torch.equal(planner(fake_scene(B=3, D=32, seed=9), other)["plan"], plan)
    assert torch.equal(planner({}, batch)["plan"], plan)
    # ego status (LEAK) is read exactly when the switch is on; the history always
    status = dict(batch, ego_status=batch["ego_status"] + 3.0)
    assert torch.equal(planner({}, status)["plan"], plan) != use_ego_status
    moved = dict(batch, ego_history=batch["ego_history"] * 2.0)
    assert not torch.equal(planner({}, moved)["plan"], plan)


def test_ego_mlp_bad_arguments():
    with pytest.raises(ValueError, match="num_layers >= 2"):
        EgoMLPPlanner(num_layers=1)
    with pytest.raises(ValueError, match="ego_history must be"):
        EgoMLPPlanner(hidden_dim=8)(
            {}, {"ego_history": torch.zeros(2, 3, 3), "ego_status": torch.zeros(2, 3)}
        )


@pytest.mark.parametrize("name", list(BASELINES))
def test_hydra_configs_instantiate(name):
    with initialize_config_dir(config_dir=str(CONF / "model" / "planner"), version_base="1.3"):
        planner = instantiate(compose(config_name=name))
    assert type(planner) is BASELINES[name]
    assert planner.eval()(fake_scene(B=3), fake_batch(B=3))["plan"].shape == (3, 6, 2)


# ---------------------------------------------------------------- inside the Lightning module


def compose_train(tmp_path: Path, *overrides: str):
    paths = [
        f"paths.data_dir={tmp_path / 'data'}",
        f"paths.log_dir={tmp_path}",
        f"paths.output_dir={tmp_path}",
    ]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="train", overrides=[*paths, *TINY_DATA, *overrides])


def validate(module: NTTLitModule, batch: dict) -> dict[str, float]:
    trainer = Trainer(accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False)
    return trainer.validate(module, dataloaders=DataLoader([batch], batch_size=None), verbose=False)[0]


def test_parameter_free_planner_with_the_plan_loss_on(tmp_path):
    """Stage e2e (plan loss on) with const_vel, as ntt-train builds it: validation runs, its
    metrics are the const-vel reference's, and a training step still back-propagates (into
    perception only)."""
    cfg = compose_train(tmp_path, *TINY_MODEL, "model/planner=const_vel", "stage=e2e")
    adapt_to_planner(cfg)  # no target module: L_target off
    module = NTTLitModule.from_config(cfg)
    batch = fake_batch(B=3, seed=4)
    batch["ego_history"][:, 2, 1] = -0.5  # const-vel drifts sideways: a nonzero L2
    out = validate(module, batch)
    l2 = out["val/all/l2_stp3_avg"]
    assert l2 > 0 and l2 == pytest.approx(out["val/const_vel/all/l2_stp3_avg"])
    assert "val/loss/plan_reg" in out and "val/loss/target" not in out
    module.train()
    loss, logs = module.objective(module(batch), batch)  # training_step's loss, without its logging
    loss.backward()
    assert logs["loss_group/plan"] > 0
    assert next(module.model.encoder.parameters()).grad is not None


@pytest.mark.parametrize("stage", ["perception", "e2e"])
@pytest.mark.parametrize("planner", ["const_vel", "nav_follow"])
def test_rule_based_planner_swapped_into_a_checkpoint(tmp_path, planner, stage):
    """A perception checkpoint (plan loss off) or an NTT e2e one (plan and target losses on):
    the loader swaps the rule-based planner in, the scene weights load, evaluation runs."""
    trained = NTTLitModule.from_config(compose_train(tmp_path, *TINY_MODEL, f"stage={stage}"))
    ckpt = tmp_path / f"{stage}.ckpt"
    config = trained.hparams["config"]
    torch.save({"state_dict": trained.state_dict(), "hyper_parameters": {"config": config}}, ckpt)
    module, run_cfg = load_module(ckpt, planner=planner)
    assert type(module.model.planner) is BASELINES[planner] and module.run_planner
    assert run_cfg.stage.weights.target == 0.0 and run_cfg.stage.weights.plan == (stage == "e2e")
    for key, value in trained.model.encoder.state_dict().items():
        assert torch.equal(module.model.encoder.state_dict()[key], value)
    out = validate(module, fake_batch(B=3, seed=4))
    assert out["val/all/l2_stp3_avg"] == out["val/all/l2_stp3_avg"]  # a number, not NaN
    assert ("val/loss/plan_reg" in out) == (stage == "e2e")


def checked(tmp_path: Path, *overrides: str) -> None:
    """The checks ``ntt-train`` runs before training: adapt_to_planner, then check_config."""
    cfg = compose_train(tmp_path, *overrides)
    adapt_to_planner(cfg)
    check_config(cfg)


def test_check_config_refuses_to_train_a_parameter_free_planner(tmp_path):
    for planner in ("const_vel", "nav_follow"):
        with pytest.raises(ValueError, match="has no learnt parameters"):
            checked(tmp_path, f"model/planner={planner}", "stage=e2e")
        checked(tmp_path, f"model/planner={planner}", "stage=e2e", "train=false")  # evaluation only
        checked(tmp_path, f"model/planner={planner}", "stage=e2e", "stage.weights.plan=0")
    checked(tmp_path, "experiment=table1_ego_mlp", "init_from=null")
