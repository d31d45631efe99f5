"""The navigation-following planner: drive along the navigation path at the current speed.

No learnt parameters; it ignores the scene. It shows how much the path alone gives: the same
past-only speed as the constant-velocity plan (:func:`ntt.planning.baselines.past_velocity`,
an **EGO STATUS-like input**: the ego's last 0.5 s displacement), but the path's shape instead
of a straight line.

    v   = |last history displacement| / 0.5 s                         (m/s)
    s_0 = arc length of the projection of the ego origin onto nav_path  (m)
    waypoint k = the point at arc length s_0 + v * k * dt along nav_path, k = 1 .. num_steps

(linear interpolation between path points; beyond the last point the path is extended along its
last segment).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT
from ntt.planning.baselines import past_velocity, plan_times
from ntt.planning.polyline import points_at, project_points


def nav_follow_plan(
    nav_path: Tensor, ego_history: Tensor, num_steps: int = FUTURE_FRAMES, dt: float = KEYFRAME_DT
) -> Tensor:
    """The plan (B, num_steps, 2) (m, t0 ego frame) that follows ``nav_path`` (B, m + 1, 2) at the
    speed of ``ego_history`` (B, 4, 3), see the module docstring. Vectorised over the batch."""
    speed = past_velocity(ego_history).norm(dim=-1)  # (B,) m/s
    origin = torch.zeros_like(nav_path[:, :1])
    s0 = project_points(nav_path, origin)[1]  # (B, 1)
    s = s0 + speed[:, None] * plan_times(num_steps, dt, nav_path)[None]  # (B, num_steps)
    return points_at(nav_path, s)


class NavFollowPlanner(nn.Module):
    """forward(scene, batch) -> {plan (B, k, 2)} = :func:`nav_follow_plan` of
    ``batch['nav_path']`` and ``batch['ego_history']`` (EGO STATUS-like, the past speed).

    Not a :class:`~ntt.model.planner.base.PlannerBase`: it has no token width D and no parameters.

    Args:
        num_steps: k plan waypoints (default 6).  dt: time between waypoints (s, default 0.5).
    """

    def __init__(self, num_steps: int = FUTURE_FRAMES, dt: float = KEYFRAME_DT):
        super().__init__()
        self.num_steps, self.dt = num_steps, dt

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        return {"plan": nav_follow_plan(batch["nav_path"], batch["ego_history"], self.num_steps, self.dt)}
