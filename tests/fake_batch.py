"""A random collated batch with exactly the keys, shapes and dtypes of docs/architecture.md.

For model / loss / planner tests until (and besides) the real data pipeline. Import it from a
test as ``from fake_batch import fake_batch`` (pytest puts tests/ on sys.path).
Values are plausible, not physical: map elements and agents lie inside the BEV range, futures
follow each agent's velocity, the ego drives straight at ``ego_status`` speed. Padding: the last
map element and the last agent of every sample after the first are invalid (mask False).
"""

from __future__ import annotations

import math

import torch

X_RANGE, Y_RANGE = (-30.0, 30.0), (-15.0, 15.0)


def _uniform(g: torch.Generator, shape: tuple[int, ...], lo: float, hi: float) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(shape, generator=g)


def fake_batch(B: int = 2, M: int = 5, A: int = 4, seed: int = 0) -> dict[str, torch.Tensor]:
    """Collated batch: B samples, M (padded) map elements, A (padded) agents. Deterministic in ``seed``."""
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(1, 7, dtype=torch.float32) * 0.5  # future times (s), (6,)

    # Map: straight segments from a random start in a random direction, 20 points each.
    start = torch.stack([_uniform(g, (B, M), -25, 25), _uniform(g, (B, M), -12, 12)], -1)
    ang = _uniform(g, (B, M), -math.pi, math.pi)
    direction = torch.stack([ang.cos(), ang.sin()], -1)
    s = torch.linspace(0.0, 6.0, 20)
    map_points = start[:, :, None] + s[None, None, :, None] * direction[:, :, None]
    map_points[..., 0] = map_points[..., 0].clamp(*X_RANGE)
    map_points[..., 1] = map_points[..., 1].clamp(*Y_RANGE)
    map_mask = torch.ones(B, M, dtype=torch.bool)
    map_mask[1:, -1:] = False

    # Agents: boxes in range, velocities, constant-velocity futures.
    xy = torch.stack([_uniform(g, (B, A), -25, 25), _uniform(g, (B, A), -12, 12)], -1)
    yaw = _uniform(g, (B, A), -math.pi, math.pi)
    speed = _uniform(g, (B, A), 0.0, 8.0)
    vel = speed[..., None] * torch.stack([yaw.cos(), yaw.sin()], -1)
    length, width = _uniform(g, (B, A, 1), 3.5, 5.0), _uniform(g, (B, A, 1), 1.6, 2.1)
    agent_box = torch.cat([xy, length, width, yaw[..., None]], -1)
    fut_xy = xy[:, :, None] + t[None, None, :, None] * vel[:, :, None]
    agent_future = torch.cat([fut_xy, yaw[:, :, None, None].expand(B, A, 6, 1)], -1)
    agent_future_mask = torch.ones(B, A, 6, dtype=torch.bool)
    if A > 1:
        agent_future_mask[:, 0, 4:] = False  # one agent leaves the scene early
    agent_mask = torch.ones(B, A, dtype=torch.bool)
    agent_mask[1:, -1:] = False

    # Ego: straight ahead at its speed.
    ego_speed = _uniform(g, (B,), 2.0, 10.0)
    ego_future = torch.zeros(B, 6, 3)
    ego_future[..., 0] = ego_speed[:, None] * t
    ego_history = torch.zeros(B, 4, 3)
    ego_history[..., 0] = -ego_speed[:, None] * torch.tensor([1.5, 1.0, 0.5, 0.0])
    nav_path = torch.zeros(B, 11, 2)
    nav_path[..., 0] = torch.arange(11, dtype=torch.float32) * 5.0 - 1.0
    nav_path[..., 1] = _uniform(g, (B, 1), -1.0, 1.0)

    raster = (torch.rand(B, 8, 120, 60, generator=g) > 0.8).float()
    # Decision keys (drawn without g, so the keys above keep their values): sample 0 is a decision
    # sample at a junction 10 m ahead, exit 0 (the route's) straight on, exit 1 to the left.
    decision = torch.arange(B) == 0
    s20 = torch.linspace(0.0, 1.0, 20)
    straight = torch.stack([10.0 + 50.0 * s20, torch.zeros(20)], -1)
    left = torch.stack(
        [10.0 + 10.0 * s20.mul(math.pi / 2).sin(), 10.0 - 10.0 * s20.mul(math.pi / 2).cos()], -1
    )
    exit_lanes = torch.stack([straight, left])[None].repeat(B, 1, 1, 1)
    turn_path = nav_path.clone()
    turn_path[:, 3:, 0], turn_path[:, 3:, 1] = 14.0, torch.arange(8, dtype=torch.float32) * 5.0
    exit_nav = torch.stack([nav_path, turn_path], 1)
    return {
        "map_points": map_points,
        "map_class": torch.randint(0, 4, (B, M), generator=g),
        "map_mask": map_mask,
        "agent_box": agent_box,
        "agent_vel": vel,
        "agent_class": torch.randint(0, 4, (B, A), generator=g),
        "agent_future": agent_future,
        "agent_future_mask": agent_future_mask,
        "agent_mask": agent_mask,
        "ego_history": ego_history,
        "ego_future": ego_future,
        "ego_future_mask": torch.ones(B, 6, dtype=torch.bool),
        "ego_status": torch.stack([ego_speed, torch.zeros(B), torch.zeros(B)], -1),  # LEAK (ego status)
        "command": torch.full((B,), 2, dtype=torch.int64),  # LEAK (from GT future): straight
        "turning": torch.zeros(B, dtype=torch.bool),  # LEAK (from GT future)
        "nav_path": nav_path,
        "nav_error": torch.zeros(B, 3),
        "raster": raster,
        "ego_size": torch.tensor([[4.084, 1.85]]).expand(B, 2).clone(),
        "meta": torch.stack([torch.arange(B), torch.zeros(B, dtype=torch.int64)], -1),
        "decision": decision,
        "exit_nav": exit_nav,
        "exit_mask": decision[:, None].expand(B, 2).clone(),
        "exit_lanes": exit_lanes,
        "exit_lane_exit": torch.tensor([[0, 1]]).expand(B, 2).clone(),
        "exit_lane_mask": decision[:, None].expand(B, 2).clone(),
    }
