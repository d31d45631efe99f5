"""What drives the simulated ego: a trained checkpoint's model, a rule-based planner, or the
expert's log. Each returns, at a re-plan, one plan per route: (R, 6, 2) waypoints 0.5 s apart in
the ego frame of the current simulated pose (x forward, y left, m), every planner's contract, and
a planner with a target module also its target candidates and chosen target (:class:`Plans`).

``expert`` replays the logged drive: its waypoints are the log's ego positions 0.5 .. 3 s after
the current step, seen from the simulated pose. Driven through the tracker it must score near the
top in ``sim.traffic=log``, or the simulator is wrong.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import Tensor, nn

from ntt.frames import FUTURE_FRAMES, STEPS_PER_KEYFRAME, to_ego
from ntt.sim.observation import RouteObserver

EXPERT = "expert"


@dataclass
class Plans:
    """One re-plan of R routes, in the ego frame of each route's pose (m).

    plan (R, K, 2); target_candidates (R, N, 2) and target_mask (R, N) bool, target_point (R, 2):
    a target planner's candidates and choice (None for the others)."""

    plan: np.ndarray
    target_candidates: np.ndarray | None = None
    target_mask: np.ndarray | None = None
    target_point: np.ndarray | None = None


class Driver(Protocol):
    name: str

    def plan(self, batch: dict[str, Tensor], step: int, observers: Sequence[RouteObserver]) -> Plans:
        """The plans of the R routes at ``step`` from their collated observations ``batch``."""
        ...


def _numpy(out: dict[str, Tensor], key: str) -> np.ndarray | None:
    return out[key].float().cpu().numpy() if key in out else None


class ModelDriver:
    """A module whose ``model(batch)`` returns ``plan`` (an NTTLitModule of a checkpoint, with its
    own or a swapped-in planner), run in inference mode on ``device``."""

    def __init__(self, module: nn.Module, name: str, device: str = "cpu"):
        self.module, self.name, self.device = module.to(device).eval(), name, torch.device(device)

    @torch.inference_mode()
    def plan(self, batch: dict[str, Tensor], step: int, observers: Sequence[RouteObserver]) -> Plans:
        out = self.module.model({k: v.to(self.device) for k, v in batch.items()})
        mask = out["target_mask"].cpu().numpy() if "target_mask" in out else None
        return Plans(_numpy(out, "plan"), _numpy(out, "target_candidates"), mask, _numpy(out, "target_point"))


class RulePlanner:
    """A planner module without learnt parameters that ignores the scene (``const_vel``,
    ``nav_follow``): ``planner({}, batch)['plan']``, no checkpoint needed."""

    def __init__(self, planner: nn.Module, name: str):
        if any(True for _ in planner.parameters()):
            raise ValueError(f"planner {name!r} has learnt weights: drive it from a checkpoint (ckpt_path=)")
        self.planner, self.name = planner.eval(), name

    @torch.inference_mode()
    def plan(self, batch: dict[str, Tensor], step: int, observers: Sequence[RouteObserver]) -> Plans:
        return Plans(self.planner({}, batch)["plan"].float().numpy())


class ExpertDriver:
    """The expert's logged drive as a plan from the simulated pose (see the module docstring)."""

    name = EXPERT

    def __init__(self, logs: Sequence[np.ndarray]):
        self.logs = logs  # per route: the logged ego positions (T, 2)

    def plan(self, batch: dict[str, Tensor], step: int, observers: Sequence[RouteObserver]) -> Plans:
        steps = step + STEPS_PER_KEYFRAME * np.arange(1, FUTURE_FRAMES + 1)
        plans = []
        for log, obs in zip(self.logs, observers, strict=True):
            xy = log[np.minimum(steps, len(log) - 1)]
            plans.append(to_ego(xy, obs.ego.xy[step], float(obs.ego.yaw[step])))
        return Plans(np.stack(plans).astype(np.float32))
