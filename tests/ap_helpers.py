"""Helpers for the AP metric tests (map, detection, motion): polylines, logits of chosen class
probabilities, exact dict equality. Import as ``from ap_helpers import ...`` (tests/ is on sys.path)."""

from __future__ import annotations

import pytest
import torch

P = 20  # points per polyline


def line(x0: float, y0: float, x1: float, y1: float, n: int = P) -> torch.Tensor:
    """A straight polyline (n, 2) from (x0, y0) to (x1, y1)."""
    t = torch.linspace(0.0, 1.0, n)[:, None]
    return torch.tensor([x0, y0]) * (1 - t) + torch.tensor([x1, y1]) * t


def logits_for(cls: list[int], prob: list[float]) -> torch.Tensor:
    """Logits (Q, 5) whose softmax gives class ``cls[i]`` probability ``prob[i]`` (> 0.2, so it is
    the argmax) and (1 - prob) / 4 to the other 3 classes and no-object."""
    p = torch.tensor(prob, dtype=torch.float64)[:, None]
    probs = ((1 - p) / 4).expand(len(cls), 5).clone()
    probs[torch.arange(len(cls)), torch.tensor(cls)] = p[:, 0]
    return probs.log().float()


def exactly(expected: dict[str, float]):
    """Equality of metric dicts with NaN == NaN."""
    return pytest.approx(expected, rel=0, abs=0, nan_ok=True)
