"""Exit metrics on hand-made plans and exit lanes: the plan's exit, exit_match, exit_match_decided,
exit_swap_follow."""

from __future__ import annotations

import math

import pytest
import torch

from ntt.metrics.exits import NONE, ExitMatch, plan_exits

ARC = torch.linspace(0.0, math.pi / 2, 10)
# a junction 10 m ahead: exit 0 straight on (y = 0), exit 1 left (a quarter circle of radius 10 about
# (10, 10), then north along x = 20), exit 2 right (the mirror image); one lane each, 20 points
STRAIGHT = torch.stack([torch.linspace(10.0, 60.0, 20), torch.zeros(20)], -1)
LEFT = torch.cat(
    [
        torch.stack([10.0 + 10.0 * ARC.sin(), 10.0 - 10.0 * ARC.cos()], -1),
        torch.stack([torch.full((10,), 20.0), torch.linspace(13.0, 40.0, 10)], -1),
    ]
)
RIGHT = LEFT * torch.tensor([1.0, -1.0])
LANES = torch.stack([STRAIGHT, LEFT, RIGHT])  # (3, 20, 2)
LANE_EXIT = torch.tensor([0, 1, 2])


def plans(*ends: tuple[float, float]) -> torch.Tensor:
    """Straight plans (B, 6, 2) from the ego to each end point."""
    end = torch.tensor(ends)
    return torch.linspace(1 / 6, 1.0, 6)[None, :, None] * end[:, None]


def batch(b: int) -> tuple[torch.Tensor, ...]:
    """gt_mask, decision, exit_lanes, exit_lane_exit, exit_lane_mask of b decision samples."""
    return (
        torch.ones(b, 6, dtype=torch.bool),
        torch.ones(b, dtype=torch.bool),
        LANES[None].repeat(b, 1, 1, 1),
        LANE_EXIT[None].repeat(b, 1),
        torch.ones(b, 3, dtype=torch.bool),
    )


def exits_of(*ends: tuple[float, float]) -> list[int]:
    _, _, lanes, lane_exit, mask = batch(len(ends))
    return plan_exits(plans(*ends)[:, -1], lanes, lane_exit, mask, 2.5, 1.0).tolist()


def test_the_exit_of_a_plan_is_the_nearest_exit_lane():
    assert exits_of((40.0, 0.3), (20.0, 25.0), (20.0, -30.0)) == [0, 1, 2]
    # 2.4 m off the straight lane still ends in it, 2.6 m off in none (radius 2.5 m)
    assert exits_of((50.0, -2.4), (50.0, -2.6)) == [0, NONE]
    # near the junction entry every lane is near: the nearest exit must be >= 1 m nearer than the next
    assert exits_of((10.5, 0.0), (16.0, 0.0)) == [NONE, 0]  # at 16 m the turns are 1.7 m off (136^0.5 - 10)


def test_padded_lanes_do_not_count():
    _, _, lanes, lane_exit, mask = batch(1)
    mask[0, 0] = False  # the straight lane is padding
    assert plan_exits(plans((40.0, 0.0))[:, -1], lanes, lane_exit, mask, 2.5, 1.0).tolist() == [NONE]


def test_exit_match_is_100_on_the_routes_exit_and_0_on_another():
    metric = ExitMatch()
    metric.update(plans((40.0, 0.0), (55.0, 1.0)), *batch(2))
    out = metric.compute()
    assert out == {"exit_match": 100.0, "exit_none": 0.0}  # no swap: no exit_swap_follow
    metric.reset()
    metric.update(plans((20.0, 25.0), (20.0, -35.0)), *batch(2))
    assert metric.compute()["exit_match"] == 0.0


def test_exit_match_counts_only_decision_samples_with_a_full_future():
    gt_mask, decision, lanes, lane_exit, mask = batch(4)
    decision[3] = False  # a plan in another exit, but no decision sample
    gt_mask[2, 5] = False  # no full future: not counted
    metric = ExitMatch()
    metric.update(
        plans((40.0, 0.0), (30.0, 6.0), (20.0, 25.0), (20.0, 25.0)), gt_mask, decision, lanes, lane_exit, mask
    )
    out = metric.compute()
    assert out["exit_match"] == pytest.approx(50.0) and out["exit_none"] == pytest.approx(50.0)
    metric.reset()
    metric.update(plans((40.0, 0.0)), *batch(1), where=torch.tensor([False]))
    assert math.isnan(metric.compute()["exit_match"])


def test_exit_swap_follow_is_the_share_of_swapped_samples_in_the_swapped_exit():
    # sample 0 shown exit 1 and ends there, sample 1 shown exit 2 but keeps the route's, sample 2 not swapped
    metric = ExitMatch()
    nav_exit = torch.tensor([1, 2, 0])
    metric.update(plans((20.0, 25.0), (40.0, 0.0), (40.0, 0.0)), *batch(3), nav_exit=nav_exit)
    out = metric.compute()
    assert out["exit_swap_follow"] == pytest.approx(50.0) and out["exit_match"] == pytest.approx(200.0 / 3)
    with pytest.raises(ValueError, match="radius"):
        ExitMatch(radius_m=0.0)


def test_exit_match_decided_leaves_out_the_samples_whose_gt_ends_before_the_exits_part():
    # GT: sample 0 in the straight exit, 1 in the left one (cannot happen on a route, but the rule
    # is per sample), 2 before the exits part (10.5 m: every lane within 1 m), 3 straight again.
    # plans: 0 straight (match), 1 straight, 2 straight (counted by exit_match only), 3 left (miss)
    gt = plans((40.0, 0.0), (20.0, 25.0), (10.5, 0.0), (50.0, 0.5))
    metric = ExitMatch()
    metric.update(plans((40.0, 0.3), (40.0, 0.0), (40.0, 0.0), (20.0, 25.0)), *batch(4), gt=gt)
    out = metric.compute()
    assert out["exit_match"] == pytest.approx(75.0)
    assert out["exit_match_decided"] == pytest.approx(50.0)  # samples 0 and 3: one match
    metric.reset()
    metric.update(gt, *batch(4), gt=gt)  # the GT scores 100 % on its own decided samples
    assert metric.compute()["exit_match_decided"] == pytest.approx(100.0)
    metric.reset()
    metric.update(plans((40.0, 0.0)), *batch(1))  # no GT given: no key
    assert "exit_match_decided" not in metric.compute()
    metric.update(plans((40.0, 0.0)), *batch(1), gt=plans((10.5, 0.0)))  # no decided sample: NaN
    assert math.isnan(metric.compute()["exit_match_decided"])
