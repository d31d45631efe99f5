"""The navigation-following planner: drive along the navigation path at the current speed.

No learnt parameters; it ignores the scene. It shows how much the path alone gives: the same
past-only speed as the constant-velocity plan (:func:`ntt.planning.baselines.past_velocity`,
an **EGO STATUS-like input**: the ego's last 0.5 s displacement), but the path's shape instead
of a straight line.

    v   = |last history displacement| / 0.5 s                         (m/s)
    s_0 = arc length of the projection of the ego origin onto nav_path  (m)
    d   = signed lateral offset of the ego from the path at s_0 (left +)  (m)
    waypoint k = P(s_k) + d n(s_k),  s_k = s_0 + v * k * dt,  k = 1 .. num_steps

with P(s) the point at arc length s along nav_path (linear interpolation; beyond the last point
the path is extended along its last segment) and n(s) its unit left normal (central difference
over +-``normal_step`` m). ``keep_offset=True`` (default) keeps the ego's lateral offset, so it
drives the path's *shape* from its own lane (the path is road-level and meters off);
``keep_offset=False`` (d = 0) drives onto the path itself, jumping to it within the first step.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT
from ntt.planning.baselines import past_velocity, plan_times
from ntt.planning.polyline import points_at, project_points


def normals_at(poly: Tensor, s: Tensor, step: float = 0.5) -> Tensor:
    """Unit left normals (B, K, 2) of polylines (B, N, 2) at arc lengths ``s`` (B, K), from the
    chord between the points ``step`` m before and after (extended past the ends)."""
    d = points_at(poly, s + step) - points_at(poly, s - step)
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return torch.stack([-d[..., 1], d[..., 0]], dim=-1)


def nav_follow_plan(
    nav_path: Tensor,
    ego_history: Tensor,
    num_steps: int = FUTURE_FRAMES,
    dt: float = KEYFRAME_DT,
    keep_offset: bool = True,
    normal_step: float = 0.5,
) -> Tensor:
    """The plan (B, num_steps, 2) (m, t0 ego frame) that follows ``nav_path`` (B, m + 1, 2) at the
    speed of ``ego_history`` (B, 4, 3), see the module docstring. Vectorised over the batch."""
    speed = past_velocity(ego_history).norm(dim=-1)  # (B,) m/s
    origin = torch.zeros_like(nav_path[:, :1])
    s0 = project_points(nav_path, origin)[1]  # (B, 1)
    s = s0 + speed[:, None] * plan_times(num_steps, dt, nav_path)[None]  # (B, num_steps)
    plan = points_at(nav_path, s)
    if not keep_offset:
        return plan
    offset = ((origin - points_at(nav_path, s0)) * normals_at(nav_path, s0, normal_step)).sum(-1)  # (B, 1)
    return plan + offset[..., None] * normals_at(nav_path, s, normal_step)


class NavFollowPlanner(nn.Module):
    """forward(scene, batch) -> {plan (B, k, 2)} = :func:`nav_follow_plan` of
    ``batch['nav_path']`` and ``batch['ego_history']`` (EGO STATUS-like, the past speed).

    Not a :class:`~ntt.model.planner.base.PlannerBase`: it has no token width D and no parameters.

    Args:
        num_steps: k plan waypoints (default 6).  dt: time between waypoints (s, default 0.5).
        keep_offset: keep the ego's lateral offset from the path (default) or drive onto it.
        normal_step: half chord (m) of the path normals of ``keep_offset``.
    """

    def __init__(
        self,
        num_steps: int = FUTURE_FRAMES,
        dt: float = KEYFRAME_DT,
        keep_offset: bool = True,
        normal_step: float = 0.5,
    ):
        super().__init__()
        self.num_steps, self.dt, self.keep_offset, self.normal_step = num_steps, dt, keep_offset, normal_step

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        plan = nav_follow_plan(
            batch["nav_path"],
            batch["ego_history"],
            self.num_steps,
            self.dt,
            self.keep_offset,
            self.normal_step,
        )
        return {"plan": plan}
