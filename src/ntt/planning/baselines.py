"""Rule-based reference plans, computed from the ego's **past only** (no model, no map, no future).

The constant-velocity plan is the floor a learned planner has to beat on open-loop L2: it keeps
the ego's last observed displacement and repeats it along a straight line. ``REFERENCE_PLANS`` names
the reference plans every evaluation scores beside the model (training validation and ``ntt-eval``
alike), each a function of the collated batch.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import torch
from torch import Tensor

from ntt.frames import FUTURE_FRAMES, HISTORY_FRAMES, KEYFRAME_DT

CONST_VEL = "const_vel"  # the constant-velocity reference: its metric prefix and planner config name


def constant_velocity_plan(
    ego_history: Tensor, num_steps: int = FUTURE_FRAMES, dt: float = KEYFRAME_DT
) -> Tensor:
    """The constant-velocity plan (B, num_steps, 2) in the t0 ego frame (m).

    Uses only the past: the velocity is the last history displacement, from t0 - 0.5 s to t0,
    divided by the key-frame spacing 0.5 s (``ntt.frames.KEYFRAME_DT``); waypoint ``k`` (1-based)
    is ``v * k * dt``, a straight line from the ego origin in the direction of that displacement
    (no turning, no acceleration).

    Args:
        ego_history: (B, 4, 3) x, y, yaw at t0 - 1.5 s .. t0 in the t0 ego frame (m, rad); the
            last row is the ego at t0 (the origin). Only the last two rows are read.
        num_steps: waypoints of the plan (default 6: 3 s).
        dt: time between plan waypoints (s, default 0.5).
    """
    velocity = past_velocity(ego_history)  # (B, 2) m/s
    return velocity[:, None, :] * plan_times(num_steps, dt, velocity)[None, :, None]


def past_velocity(ego_history: Tensor) -> Tensor:
    """The ego velocity (B, 2) (m/s, t0 ego frame) from the past only: the last history
    displacement, t0 - 0.5 s -> t0, divided by the key-frame spacing ``ntt.frames.KEYFRAME_DT``.

    Args:
        ego_history: (B, 4, 3) x, y, yaw at t0 - 1.5 s .. t0 in the t0 ego frame (m, rad); only
            the last two rows are read.
    """
    if ego_history.ndim != 3 or ego_history.shape[1:] != (HISTORY_FRAMES, 3):
        raise ValueError(f"ego_history must be (B, {HISTORY_FRAMES}, 3), got {tuple(ego_history.shape)}")
    return (ego_history[:, -1, :2] - ego_history[:, -2, :2]) / KEYFRAME_DT


def plan_times(num_steps: int, dt: float, like: Tensor) -> Tensor:
    """Times (num_steps,) of the plan waypoints, ``dt * k`` for k = 1 .. num_steps (s), with the
    dtype and device of ``like``; ValueError unless num_steps >= 1 and dt > 0."""
    if num_steps < 1 or dt <= 0:
        raise ValueError(f"need num_steps >= 1 and dt > 0, got num_steps={num_steps}, dt={dt}")
    return dt * torch.arange(1, num_steps + 1, dtype=like.dtype, device=like.device)


REFERENCE_PLANS: dict[str, Callable[[Mapping[str, Tensor]], Tensor]] = {
    CONST_VEL: lambda batch: constant_velocity_plan(batch["ego_history"]),  # reads the ego's past only
}
