"""The constant-velocity planner: :func:`ntt.planning.constant_velocity_plan` behind the planner
contract, so that it can be evaluated (and swapped in) like any other planner. No learnt
parameters; it ignores the scene and the navigation path.

**EGO STATUS-like input**: it reads the ego's past motion (``batch['ego_history']``, the last
0.5 s displacement), the information "Is Ego Status All You Need?" shows to score well on
open-loop L2; compare learnt planners that do not read ego status against it with that in mind.
"""

from __future__ import annotations

from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES, KEYFRAME_DT
from ntt.planning.baselines import constant_velocity_plan


class ConstVelPlanner(nn.Module):
    """forward(scene, batch) -> {plan (B, k, 2)}: waypoint k at ``v * k * dt`` on a straight line,
    v the last history displacement / 0.5 s (m/s). Reads ``batch['ego_history']`` (B, 4, 3) only
    (EGO STATUS-like, see the module docstring).

    Not a :class:`~ntt.model.planner.base.PlannerBase`: it has no token width D and no parameters.

    Args:
        num_steps: k plan waypoints (default 6).  dt: time between waypoints (s, default 0.5).
    """

    def __init__(self, num_steps: int = FUTURE_FRAMES, dt: float = KEYFRAME_DT):
        super().__init__()
        self.num_steps, self.dt = num_steps, dt

    def forward(self, scene: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, Tensor]:
        return {"plan": constant_velocity_plan(batch["ego_history"], self.num_steps, self.dt)}
