"""EvalSuite: per-subset values equal the individual metrics on the subset's samples."""

from __future__ import annotations

import math

import pytest
import torch
from fake_batch import fake_batch
from torchmetrics import Metric

from ntt.metrics.detection_ap import DetectionAP
from ntt.metrics.exits import ExitMatch
from ntt.metrics.heading import HeadingError
from ntt.metrics.map_ap import MapAP
from ntt.metrics.motion import MotionMetrics
from ntt.metrics.offroad import OffRoad
from ntt.metrics.planning import PlanCollision, PlanL2
from ntt.metrics.subsets import SUBSETS, subset_masks
from ntt.metrics.suite import EvalSuite
from ntt.metrics.target import TargetError

B, Q = 12, 8


def _scene(seed: int = 0):
    """A fake batch with every subset populated and a fake outputs dict with every key."""
    batch = fake_batch(B=B, M=5, A=6, seed=seed)
    g = torch.Generator().manual_seed(seed + 100)
    batch["turning"] = torch.arange(B) % 2 == 0  # LEAK (from GT future) stand-in: selects subsets
    batch["command"] = torch.arange(B) % 3  # LEAK stand-in
    batch["decision"] = torch.arange(B) % 4 < 2
    batch["exit_mask"] = batch["exit_lane_mask"] = batch["decision"][:, None].expand(B, 2).clone()
    batch["ego_future_mask"][1, 5] = False  # one sample without a full future
    batch["map_class"][:, :2] = 1  # some road boundaries
    batch["raster"][:, 0] = (torch.rand(B, 120, 60, generator=g) > 0.2).float()
    gt = batch["ego_future"]
    plan = gt[..., :2] + torch.randn(B, 6, 2, generator=g)
    batch["agent_future"][2, 1, :, :2] = plan[2] + 0.3  # an agent on sample 2's plan
    batch["agent_box"][2, 1, :2] = plan[2, 0] + 0.3
    A = batch["agent_box"].shape[1]
    agent_box = torch.cat([batch["agent_box"], batch["agent_box"][:, : Q - A]], 1)
    agent_box[..., :2] += torch.randn(B, Q, 2, generator=g) * 0.8
    fut = torch.cat([batch["agent_future"], batch["agent_future"][:, : Q - A]], 1)[..., :2]
    outputs = {
        "plan": plan,
        "target_point": gt[:, -1, :2] + torch.randn(B, 2, generator=g) * 2.0,
        "map_points": torch.cat([batch["map_points"]] * 2, 1)[:, :Q]
        + torch.randn(B, Q, 20, 2, generator=g) * 0.5,
        "map_logits": torch.randn(B, Q, 5, generator=g),
        "agent_box": agent_box,
        "agent_logits": torch.randn(B, Q, 5, generator=g) * 2,
        "motion_modes": fut[:, :, None] + torch.randn(B, Q, 6, 6, 2, generator=g),
        "motion_scores": torch.randn(B, Q, 6, generator=g),
    }
    return batch, outputs


def _individual(outputs, batch):
    """Every metric run directly (no ``where``) on one batch, under the suite's names."""
    plan, gt, gm = outputs["plan"], batch["ego_future"], batch["ego_future_mask"]
    agents = (batch["agent_box"], batch["agent_future"], batch["agent_future_mask"], batch["agent_mask"])
    l2 = PlanL2()
    l2.update(plan, gt, gm)
    v = l2.compute()
    out = {f"l2_stp3_{h}s": v[f"l2_{h}s"] for h in (1, 2, 3)} | {"l2_stp3_avg": v["l2_avg"]}
    out |= {f"l2_uniad_{h}s": v[f"l2_at_{h}s"] for h in (1, 2, 3)}
    out["l2_uniad_avg"] = (v["l2_at_1s"] + v["l2_at_2s"] + v["l2_at_3s"]) / 3
    for mode in ("box", "vad"):
        col = PlanCollision(mode=mode)
        col.update(plan, gt, gm, *agents, agent_class=batch["agent_class"])
        out |= {f"col_{mode}_{k[4:]}": x for k, x in col.compute().items()}
    runs = [
        (
            OffRoad(),
            (plan, gt, gm, batch["raster"][:, 0], batch["map_points"], batch["map_class"], batch["map_mask"]),
        ),
        (HeadingError(), (plan, gt, gm, batch["nav_path"])),
        (TargetError(), (outputs["target_point"], gt, gm)),
        (
            ExitMatch(),
            (
                plan,
                gm,
                batch["decision"],
                batch["exit_lanes"],
                batch["exit_lane_exit"],
                batch["exit_lane_mask"],
                None,
                None,
                gt,
            ),
        ),
        (
            MapAP(),
            (
                outputs["map_points"],
                outputs["map_logits"],
                batch["map_points"],
                batch["map_class"],
                batch["map_mask"],
            ),
        ),
        (
            DetectionAP(),
            (
                outputs["agent_box"],
                outputs["agent_logits"],
                batch["agent_box"],
                batch["agent_class"],
                batch["agent_mask"],
            ),
        ),
        (
            MotionMetrics(),
            (outputs["agent_box"], outputs["agent_logits"], outputs["motion_modes"], outputs["motion_scores"])
            + (
                batch["agent_box"],
                batch["agent_class"],
                batch["agent_future"],
                batch["agent_future_mask"],
                batch["agent_mask"],
            ),
        ),
    ]
    for metric, args in runs:
        metric.update(*args)
        out |= metric.compute()
    out["n"] = gm.all(dim=1).sum()
    return {k: float(x) for k, x in out.items()}


def _same(a: dict[str, float], b: dict[str, float]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert (math.isnan(a[k]) and math.isnan(b[k])) or a[k] == pytest.approx(b[k], rel=1e-5, abs=1e-6), k


def test_subset_values_equal_individual_metrics_on_the_subset():
    batch, outputs = _scene()
    suite = EvalSuite()
    suite.update(outputs, batch)
    got = suite.compute()
    assert {k.split("/")[0] for k in got} == set(SUBSETS)
    for name, mask in subset_masks(batch).items():
        idx = mask.nonzero()[:, 0]
        assert 0 < len(idx) <= B
        sub = _individual({k: v[idx] for k, v in outputs.items()}, {k: v[idx] for k, v in batch.items()})
        _same({k.split("/", 1)[1]: v for k, v in got.items() if k.startswith(f"{name}/")}, sub)
    assert got["all/col_vad_3s"] > 0 and got["all/col_box_3s"] > 0  # the planted agent is hit
    assert not math.isnan(got["all/det_map"]) and not math.isnan(got["all/motion_minade"])


def test_subsets_partition_and_count_full_futures():
    batch, outputs = _scene(1)
    suite = EvalSuite(perception=False)
    suite.update(outputs, batch)
    got = suite.compute()
    assert got["all/n"] == B - 1  # sample 1 has no full future
    assert got["turning/n"] + got["straight/n"] == got["all/n"]
    assert got["cmd_right/n"] + got["cmd_left/n"] + got["cmd_straight/n"] == got["all/n"]


def test_one_batch_equals_three_smaller_batches_and_reset():
    batch, outputs = _scene(2)
    whole, parts = EvalSuite(), EvalSuite()
    whole.update(outputs, batch)
    for sl in (slice(0, 3), slice(3, 8), slice(8, B)):
        parts.update({k: v[sl] for k, v in outputs.items()}, {k: v[sl] for k, v in batch.items()})
    _same(whole.compute(), parts.compute())
    other_batch, other_outputs = _scene(3)
    fresh = EvalSuite()
    fresh.update(other_outputs, other_batch)
    parts.reset()
    parts.update(other_outputs, other_batch)
    _same(parts.compute(), fresh.compute())


def test_reference_nav_defaults_to_the_batch_path_and_is_used():
    batch, outputs = _scene(4)
    default, given, shifted = (EvalSuite(perception=False, subsets=("all",)) for _ in range(3))
    default.update(outputs, batch)
    given.update(outputs, batch, reference_nav=batch["nav_path"])
    _same(default.compute(), given.compute())
    turned = batch["nav_path"].flip(1)  # the same path driven the other way: ~180 deg off
    shifted.update(outputs, batch, reference_nav=turned)
    assert shifted.compute()["all/heading_err_deg"] > default.compute()["all/heading_err_deg"] + 90


def test_optional_families_and_planning_only():
    batch, outputs = _scene(5)
    planning = EvalSuite().planning_only()
    planning.update({"plan": outputs["plan"]}, batch)
    keys = {k.split("/", 1)[1] for k in planning.compute()}
    assert {
        "l2_stp3_avg",
        "l2_uniad_avg",
        "col_box_avg",
        "col_vad_avg",
        "offroad_avg",
        "boundary_cross_avg",
    } <= keys
    assert {"heading_err_deg", "heading_err_gt_deg", "n"} <= keys
    assert not any(k.startswith(("map_", "det_", "motion_", "target_")) for k in keys)
    no_target = EvalSuite(collision_modes=("vad",))
    no_target.update({k: v for k, v in outputs.items() if k != "target_point"}, batch)
    keys = {k.split("/", 1)[1] for k in no_target.compute()}
    assert "target_err" not in keys and "col_box_1s" not in keys and "det_map" in keys
    with pytest.raises(ValueError, match="perception"):
        EvalSuite().update({"plan": outputs["plan"]}, batch)
    with pytest.raises(ValueError, match="subsets"):
        EvalSuite(subsets=("all", "night"))
    with pytest.raises(ValueError, match="collision_modes"):
        EvalSuite(collision_modes=("exact",))


def _perception_runs(outputs, batch):
    """(name, metric factory, update args) of the three perception metrics on one batch."""
    agents = (outputs["agent_box"], outputs["agent_logits"])
    gt_agents = (batch["agent_box"], batch["agent_class"])
    return [
        (
            "map",
            MapAP,
            (
                outputs["map_points"],
                outputs["map_logits"],
                batch["map_points"],
                batch["map_class"],
                batch["map_mask"],
            ),
        ),
        ("det", DetectionAP, (*agents, *gt_agents, batch["agent_mask"])),
        (
            "motion",
            MotionMetrics,
            (*agents, outputs["motion_modes"], outputs["motion_scores"], *gt_agents)
            + (batch["agent_future"], batch["agent_future_mask"], batch["agent_mask"]),
        ),
    ]


def test_one_perception_instance_equals_one_instance_per_subset_with_where():
    scenes = [_scene(6), _scene(7)]
    for batch, _ in scenes:
        batch["command"] = 1 + torch.arange(B) % 2  # no sample has command 0: cmd_right is empty
    suite = EvalSuite()
    old = {name: {f: factory() for f, factory, _ in _perception_runs(*scenes[0][::-1])} for name in SUBSETS}
    for batch, outputs in scenes:
        suite.update(outputs, batch)
        for name, where in subset_masks(batch).items():  # the previous suite: one metric per subset
            for family, _, args in _perception_runs(outputs, batch):
                old[name][family].update(*args, where=where)
    got = suite.compute()
    assert set(suite.perception_metrics) == {"map", "det", "motion"}
    assert not any(set(g) & {"map", "det", "motion"} for g in suite.groups.values())  # one instance each
    for name in SUBSETS:
        expected = {f"{name}/{k}": v for m in old[name].values() for k, v in m.compute().items()}
        assert {k: got[k] for k in expected} == pytest.approx(expected, rel=0, abs=0, nan_ok=True), name
    assert all(math.isnan(got[f"cmd_right/{k}"]) for k in ("map_map", "det_map", "motion_minade"))
    assert not math.isnan(got["turning/map_map"]) and not math.isnan(got["cmd_left/motion_minade"])
    assert got["turning/map_map"] != got["straight/map_map"]


def test_subset_arguments_are_checked():
    batch, outputs = _scene(8)
    (_, _, map_args), (_, _, det_args), _ = _perception_runs(outputs, batch)
    with pytest.raises(ValueError, match="subsets"):
        MapAP().update(*map_args, subsets=torch.ones(B, 1, dtype=torch.bool))  # unnamed metric
    with pytest.raises(ValueError, match="subsets"):
        DetectionAP(subset_names=("a", "b")).update(*det_args)  # named metric without subsets
    with pytest.raises(ValueError, match="subsets"):
        DetectionAP(subset_names=("a", "b")).update(*det_args, subsets=torch.ones(B, 3, dtype=torch.bool))
    with pytest.raises(ValueError, match="subset_names"):
        MotionMetrics(subset_names=("a", "a"))
    with pytest.raises(ValueError, match="subset_names"):
        MapAP(subset_names=("all/x",))
    named = DetectionAP(subset_names=("odd", "none"))
    odd = torch.arange(B) % 2 == 1
    named.update(*det_args, where=odd, subsets=torch.stack([odd, odd], 1))  # where restricts every subset
    alone = DetectionAP()
    alone.update(*det_args, where=odd)
    assert named.compute() == pytest.approx(
        {f"{n}/{k}": v for n in ("odd", "none") for k, v in alone.compute().items()}, rel=0, abs=0
    )


def test_every_metric_syncs_by_sum_or_cat():
    suite = EvalSuite()
    metrics = [m for g in [*suite.groups.values(), suite.perception_metrics] for m in g.values()]
    assert metrics and all(isinstance(m, Metric) for m in metrics)
    for m in metrics:
        names = {getattr(fx, "__name__", "") for fx in m._reductions.values()}
        assert names <= {"sum", "dim_zero_sum", "cat", "dim_zero_cat"}, (type(m).__name__, names)


def test_subset_masks_hand_worked():
    batch = {
        "ego_future_mask": torch.ones(3, 6, dtype=torch.bool),
        "turning": torch.tensor([True, False, True]),
        "command": torch.tensor([0, 2, 1]),
        "decision": torch.tensor([False, True, True]),
    }
    masks = subset_masks(batch)
    assert list(masks) == list(SUBSETS)
    assert masks["all"].tolist() == [True, True, True]
    assert masks["turning"].tolist() == [True, False, True] and masks["straight"].tolist() == [
        False,
        True,
        False,
    ]
    assert masks["cmd_right"].tolist() == [True, False, False] and masks["cmd_left"].tolist() == [
        False,
        False,
        True,
    ]
    assert masks["cmd_straight"].tolist() == [False, True, False]
    assert masks["decision"].tolist() == [False, True, True]
    assert list(subset_masks(batch, ("turning",))) == ["turning"]
    del batch["decision"]  # data without the key serves every other subset
    assert subset_masks(batch, ("all", "turning"))["all"].tolist() == [True, True, True]
    with pytest.raises(ValueError, match="subsets"):
        subset_masks(batch, ("night",))


def test_without_plans_only_the_perception_metrics_are_scored():
    """The perception stage's validation: no planner output, the same perception values."""
    batch, outputs = _scene(seed=4)
    full, perception_only = EvalSuite(), EvalSuite()
    full.update(outputs, batch)
    perception_only.update({k: v for k, v in outputs.items() if k not in ("plan", "target_point")}, batch)
    values, only = full.compute(), perception_only.compute()
    assert only and all(k.split("/", 1)[1].startswith(("map_", "det_", "motion_")) for k in only)
    for k, v in only.items():  # NaN where a subset has nothing to score (e.g. no decision sample)
        assert v == values[k] or (math.isnan(v) and math.isnan(values[k])), k
    assert set(only) == {k for k in values if k.split("/", 1)[1].startswith(("map_", "det_", "motion_"))}
    with pytest.raises(ValueError, match="needs outputs\\['plan'\\]"):
        EvalSuite(perception=False).update({"map_points": outputs["map_points"]}, batch)
