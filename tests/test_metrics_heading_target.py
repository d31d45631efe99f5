"""HeadingError (vs the navigation path and the GT headings) and TargetError, hand-worked."""

from __future__ import annotations

import math

import pytest
import torch

from ntt.metrics.heading import HeadingError, nearest_tangent, wrap
from ntt.metrics.target import TargetError

T = 6


def _path(heading_deg: float, n: int = 11, spacing: float = 5.0, start=(-1.0, 0.0)) -> torch.Tensor:
    h = math.radians(heading_deg)
    s = torch.arange(n, dtype=torch.float64) * spacing
    return torch.stack([start[0] + s * math.cos(h), start[1] + s * math.sin(h)], -1)[None].float()


def _plan_along(heading_deg: float, step: float = 2.0) -> torch.Tensor:
    h = math.radians(heading_deg)
    s = torch.arange(1, T + 1, dtype=torch.float64) * step
    return torch.stack([s * math.cos(h), s * math.sin(h)], -1)[None].float()


def _gt(yaw_deg: float = 0.0):
    gt = torch.zeros(1, T, 3)
    gt[..., 0] = 2.0 * torch.arange(1, T + 1)
    gt[..., 2] = math.radians(yaw_deg)
    return gt, torch.ones(1, T, dtype=torch.bool)


def _run(plan, path, gt_yaw_deg=0.0, **kw):
    gt, mask = _gt(gt_yaw_deg)
    m = HeadingError(**kw)
    m.update(plan, gt, mask, path)
    return {k: v.item() for k, v in m.compute().items()}


def test_straight_path_plan_at_30_degrees():
    out = _run(_plan_along(30.0), _path(0.0))
    assert out["heading_err_deg"] == pytest.approx(30.0, abs=1e-4)
    assert out["heading_err_gt_deg"] == pytest.approx(30.0, abs=1e-4)
    assert _run(_plan_along(-30.0), _path(0.0))["heading_err_deg"] == pytest.approx(30.0, abs=1e-4)


def test_curved_path_uses_the_nearest_segment():
    path = torch.tensor([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]])  # east, then north
    plan = torch.tensor([[[2.0, 0.0], [4.0, 0.0], [6.0, 0.0], [8.0, 0.0], [9.8, 4.0], [9.8, 8.0]]])
    # headings 0, 0, 0, 0, atan2(4, 1.8), 90 deg; nearest segments: east x 4, then north (0.2 m away)
    err5 = 90.0 - math.degrees(math.atan2(4.0, 1.8))
    assert _run(plan, path)["heading_err_deg"] == pytest.approx(err5 / 6, abs=1e-4)
    tangent = nearest_tangent(plan, path)
    assert torch.allclose(tangent.float(), torch.tensor([[0.0, 0.0, 0.0, 0.0, math.pi / 2, math.pi / 2]]))


def test_wrap_around_pi():
    # path heading -179 deg, plan heading +179 deg: 2 deg apart, not 358
    out = _run(_plan_along(179.0), _path(-179.0, start=(1.0, 0.0)), gt_yaw_deg=-179.0)
    assert out["heading_err_deg"] == pytest.approx(2.0, abs=1e-3)
    assert out["heading_err_gt_deg"] == pytest.approx(2.0, abs=1e-3)
    a = torch.tensor([math.pi, -math.pi, 3 * math.pi, 0.5, -0.5 - 2 * math.pi])
    assert torch.allclose(wrap(a), torch.tensor([math.pi, math.pi, math.pi, 0.5, -0.5]))


def test_only_moving_waypoints_scored_and_static_plan_excluded():
    plan = _plan_along(30.0)
    plan[0, 3:] = plan[0, 2]  # stops after step 3: steps 4..6 keep heading 30 but are not scored
    gt, mask = _gt(0.0)
    gt[0, 3:, 2] = math.radians(90.0)  # GT yaw at the unscored steps would change the mean
    m = HeadingError()
    m.update(plan, gt, mask, _path(0.0))
    assert m.compute()["heading_err_gt_deg"].item() == pytest.approx(30.0, abs=1e-4)
    m.update(torch.zeros(1, T, 2), gt, mask, _path(0.0))  # never moves: left out
    assert m.compute()["heading_err_deg"].item() == pytest.approx(30.0, abs=1e-4)
    m2 = HeadingError()
    m2.update(torch.zeros(1, T, 2), gt, mask, _path(0.0))
    assert math.isnan(m2.compute()["heading_err_deg"].item())


def test_per_sample_mean_then_mean_over_samples_and_where():
    plan = torch.cat([_plan_along(10.0), _plan_along(40.0), _plan_along(90.0)])
    plan[0, 1:] = plan[0, 0]  # sample 0 moves once (10 deg): weighs as much as sample 1
    gt, mask = _gt(0.0)
    gt, mask = gt.expand(3, T, 3), mask.expand(3, T)
    m = HeadingError()
    m.update(plan, gt, mask, _path(0.0).expand(3, 11, 2), where=torch.tensor([True, True, False]))
    assert m.compute()["heading_err_deg"].item() == pytest.approx(25.0, abs=1e-4)


def test_degenerate_reference_path_rejected():
    with pytest.raises(ValueError, match="direction"):
        _run(_plan_along(0.0), torch.zeros(1, 11, 2))


def test_target_error_and_miss():
    gt, mask = _gt(0.0)  # end point (12, 0)
    gt, mask = gt.expand(3, T, 3).clone(), mask.expand(3, T).clone()
    target = torch.tensor([[15.0, 4.0], [12.0, 1.0], [100.0, 0.0]])  # errors 5, 1, (88: excluded)
    mask[2, 0] = False
    m = TargetError()
    m.update(target, gt, mask)
    out = m.compute()
    assert out["target_err"].item() == pytest.approx(3.0)
    assert out["target_miss"].item() == pytest.approx(50.0)
    m6 = TargetError(miss_m=5.0)  # an error equal to the threshold is not a miss
    m6.update(target, gt, mask)
    assert m6.compute()["target_miss"].item() == 0.0
    with pytest.raises(ValueError, match="threshold"):
        TargetError(miss_m=0.0)
    empty = TargetError()
    empty.update(target, gt, mask, where=torch.zeros(3, dtype=torch.bool))
    assert math.isnan(empty.compute()["target_err"].item())
