"""The five planners end to end on a fake scene: outputs, gradients, teacher forcing, the VAD
command selection, the LEAK switches and the Hydra configs."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from fake_batch import fake_batch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from planner_scene import fake_scene

from ntt.losses.planning_loss import PlanRegressionLoss
from ntt.losses.target_loss import TargetLoss
from ntt.model.planner import (
    NoTargetPlanner,
    NTTPlanner,
    TargetCmdPlanner,
    TargetEmbPlanner,
    TargetPlanner,
    VADPlanner,
    nearest_candidate,
)
from ntt.model.planner.base import gather_points
from ntt.model.planner.vad import select_mode

D = 32
PLANNERS = {
    "ntt": NTTPlanner,
    "no_target": NoTargetPlanner,
    "target_emb": TargetEmbPlanner,
    "target_cmd": TargetCmdPlanner,
    "vad": VADPlanner,
}
CONF = Path(__file__).resolve().parents[1] / "conf" / "model" / "planner"


def _inputs(B: int = 3, seed: int = 0):
    batch = fake_batch(B=B, seed=seed)
    batch["command"] = torch.arange(B) % 3  # LEAK (from GT future): every command once
    return fake_scene(B=B, D=D, seed=seed), batch


@pytest.mark.parametrize("use_ego_status", [False, True])
@pytest.mark.parametrize("kind", list(PLANNERS))
def test_outputs_and_gradients_reach_every_parameter(kind, use_ego_status):
    torch.manual_seed(0)
    planner = PLANNERS[kind](dim=D, num_heads=4, use_ego_status=use_ego_status).train()
    scene, batch = _inputs()
    out = planner(scene, batch)
    assert out["plan"].shape == (3, 6, 2) and torch.isfinite(out["plan"]).all()
    loss = PlanRegressionLoss()(out, batch)["plan_reg"]
    if isinstance(planner, TargetPlanner):
        n_t = out["target_candidates"].shape[1]
        assert out["target_logits"].shape == out["target_mask"].shape == (3, n_t)
        assert out["target_point"].shape == (3, 2)
        loss = loss + TargetLoss()(out, batch)["target"]
    loss.backward()
    missing = [n for n, p in planner.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert not missing, missing
    assert (planner.ego_status_mlp is not None) == use_ego_status


def test_ego_status_switch_changes_the_plan():
    torch.manual_seed(0)
    planner = NTTPlanner(dim=D, use_ego_status=True).eval()
    scene, batch = _inputs()
    plan = planner(scene, batch)["plan"]
    batch["ego_status"] = batch["ego_status"] + 3.0
    assert not torch.allclose(planner(scene, batch)["plan"], plan)


def test_teacher_forcing_in_training_predicted_target_in_eval():
    torch.manual_seed(0)
    planner = NTTPlanner(dim=D, teacher_forcing=True)
    scene, batch = _inputs()
    batch["ego_future_mask"][2, -1] = False  # no 3 s future: falls back to the predicted target
    tokens, mask = scene["scene_tokens"], scene["scene_mask"]
    for training in (True, False):
        planner.train(training)
        out = planner(scene, batch)
        cand, cmask = out["target_candidates"], out["target_mask"]
        p = planner.navigation(batch["nav_path"])
        predicted = gather_points(cand, out["target_logits"].argmax(-1))
        torch.testing.assert_close(out["target_point"], predicted)
        used = predicted.clone()
        if training:
            gt = gather_points(cand, nearest_candidate(cand, cmask, batch["ego_future"][:, -1, :2]))
            used[:2] = gt[:2]
        torch.testing.assert_close(out["plan"], planner.completion(p, tokens, mask, used))


def test_target_offsets_move_the_target_point_and_learn_from_their_own_term():
    torch.manual_seed(0)
    planner = NTTPlanner(dim=D, target_offsets=True, teacher_forcing=False).train()
    scene, batch = _inputs()
    out = planner(scene, batch)
    cand, offsets = out["target_candidates"], out["target_offsets"]
    assert offsets.shape == cand.shape
    chosen = out["target_logits"].argmax(-1)
    torch.testing.assert_close(out["target_point"], gather_points(cand + offsets, chosen))
    p = planner.navigation(batch["nav_path"])
    torch.testing.assert_close(  # completion is conditioned on the refined target
        out["plan"], planner.completion(p, scene["scene_tokens"], scene["scene_mask"], out["target_point"])
    )
    PlanRegressionLoss()(out, batch)["plan_reg"].backward(retain_graph=True)
    assert planner.target_head.g_off.weight.grad is None  # the plan loss does not move the offsets
    TargetLoss()(out, batch)["target_offset"].backward()
    assert planner.target_head.g_off.weight.grad.abs().sum() > 0


def test_vad_command_selects_its_mode():
    torch.manual_seed(0)
    planner = VADPlanner(dim=D).eval()
    scene, batch = _inputs()
    out = planner(scene, batch)
    assert out["plan_modes"].shape == (3, 3, 6, 2)
    for b, c in enumerate(batch["command"].tolist()):
        torch.testing.assert_close(out["plan"][b], out["plan_modes"][b, c])
    batch["command"] = torch.tensor([1, 2, 0])
    torch.testing.assert_close(
        planner(scene, batch)["plan"], out["plan_modes"][torch.arange(3), batch["command"]]
    )
    modes = torch.arange(2 * 3 * 6 * 2, dtype=torch.float32).view(2, 3, 6, 2)
    torch.testing.assert_close(
        select_mode(modes, torch.tensor([2, 0])), torch.stack([modes[0, 2], modes[1, 0]])
    )


def test_command_planners_reject_bad_commands():
    scene, batch = _inputs()
    batch["command"] = torch.tensor([0, 3, 1])
    for cls in (TargetCmdPlanner, VADPlanner):
        with pytest.raises(ValueError, match="command"):
            cls(dim=D)(scene, batch)


def test_intent_sources():
    torch.manual_seed(0)
    scene, batch = _inputs()
    emb, cmd = TargetEmbPlanner(dim=D), TargetCmdPlanner(dim=D)
    p_emb = emb.intent(batch)
    torch.testing.assert_close(p_emb, emb.embedding.expand(3, -1))  # the same P for every sample
    p_cmd = cmd.intent(batch)
    torch.testing.assert_close(p_cmd, cmd.command_embedding.weight[batch["command"]])


@pytest.mark.parametrize("kind", [*PLANNERS, "ntt+dense"])
def test_hydra_configs_instantiate(kind):
    name, _, preset = kind.partition("+")
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name=name, overrides=[f"candidates={preset}"] if preset else [])
    cfg.dim = D
    planner = instantiate(cfg)
    assert type(planner) is PLANNERS[name]
    scene, batch = _inputs()
    assert planner.eval()(scene, batch)["plan"].shape == (3, 6, 2)
    raw = (CONF / f"{name}.yaml").read_text().splitlines()
    keys = [line for line in raw if line and not line.startswith("#") and ":" in line]
    assert all("#" in line for line in keys), "every config key is commented"
