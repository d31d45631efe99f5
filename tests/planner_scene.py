"""Helpers for the planner and planning-loss tests: a fake scene-encoder output and logits that
decode to chosen classes. Import as ``from planner_scene import ...`` (tests/ is on sys.path)."""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import OmegaConf

from ntt.model.planner.candidates import CandidateConfig
from ntt.vocabulary import AGENT_CLASSES, MAP_CLASSES

assert len(AGENT_CLASSES) == len(MAP_CLASSES)  # class_logits serves both

NUM_CLASSES = len(MAP_CLASSES)  # = len(AGENT_CLASSES); logits carry one more (no-object)


def class_logits(classes: list[int] | torch.Tensor, confident: bool = True) -> torch.Tensor:
    """Logits (N, 5) whose softmax puts ~1.0 on ``classes`` (or, with ``confident=False``,
    0.2 on every class: below any 0.5 threshold). A class of -1 means no-object."""
    classes = torch.as_tensor(classes, dtype=torch.int64)
    logits = torch.zeros(len(classes), NUM_CLASSES + 1)
    if confident:
        logits[torch.arange(len(classes)), classes] = 20.0
    return logits


def fake_scene(B: int = 2, Q_m: int = 6, Q_a: int = 5, D: int = 32, seed: int = 0) -> dict[str, torch.Tensor]:
    """A random scene dict with the keys and shapes a planner reads (docs/architecture.md).
    Half the map instances are confident centerlines (straight lines ahead of the ego)."""
    g = torch.Generator().manual_seed(seed)
    map_classes = torch.tensor([3 if q % 2 == 0 else q % 3 for q in range(Q_m)])
    y0 = -6.0 + 12.0 * torch.rand(B, Q_m, 1, generator=g)
    x = torch.linspace(-5.0, 28.0, 20)
    map_points = torch.stack([x.expand(B, Q_m, 20), y0.expand(B, Q_m, 20)], dim=-1)
    t = torch.arange(1, 7, dtype=torch.float32) * 0.5
    agent_xy = torch.stack(
        [torch.rand(B, Q_a, generator=g) * 40 - 10, torch.rand(B, Q_a, generator=g) * 20 - 10], -1
    )
    motion = agent_xy[:, :, None, None] + t[None, None, None, :, None] * torch.randn(
        B, Q_a, 6, 1, 2, generator=g
    )
    tokens = torch.randn(B, Q_m + Q_a, D, generator=g)
    mask = torch.ones(B, Q_m + Q_a, dtype=torch.bool)
    mask[1:, -1] = False
    return {
        "map_tokens": tokens[:, :Q_m],
        "agent_tokens": tokens[:, Q_m:],
        "scene_tokens": tokens,
        "scene_mask": mask,
        "map_logits": class_logits(map_classes).expand(B, -1, -1).clone(),
        "map_points": map_points,
        "agent_logits": class_logits(torch.zeros(Q_a, dtype=torch.int64)).expand(B, -1, -1).clone(),
        "agent_box": torch.cat([agent_xy, torch.full((B, Q_a, 2), 4.0), torch.zeros(B, Q_a, 1)], -1),
        "motion_modes": motion,
        "motion_scores": torch.randn(B, Q_a, 6, generator=g),
    }


PRESETS = Path(__file__).resolve().parents[1] / "conf" / "model" / "planner" / "candidates"
DENSE = CandidateConfig.from_any(OmegaConf.load(PRESETS / "dense.yaml"))


def random_map(B: int, Q: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Random curvy polylines (float64, 20 points, ~2-3 m segments) with random class logits."""
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(B, Q, 5, generator=g, dtype=torch.float64) * 4
    steps = torch.randn(B, Q, 19, 2, generator=g, dtype=torch.float64) + torch.tensor(
        [2.0, 0.0], dtype=torch.float64
    )
    start = torch.randn(B, Q, 1, 2, generator=g, dtype=torch.float64) * 15 + torch.tensor(
        [10.0, 0.0], dtype=torch.float64
    )
    points = torch.cat([start, start + steps.cumsum(2)], dim=2)
    points[0, 0, 5] = points[0, 0, 4]  # a zero-length segment: its offsets coincide with the line
    return logits, points
