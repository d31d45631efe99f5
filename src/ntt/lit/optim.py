"""AdamW with a linear warm-up followed by cosine annealing, stepped every optimizer step.

Paper: AdamW, lr 1e-4, weight decay 0.01, cosine annealing. VAD adds a 500-iteration linear warm-up
(and gradient clipping, set on the trainer as ``gradient_clip_val``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

# the AdamW keyword arguments of each optim.implementation
IMPLEMENTATIONS = {"fused": {"fused": True}, "foreach": {"foreach": True}, "for_loop": {"foreach": False}}


@dataclass
class OptimConfig:
    """lr: peak learning rate; weight_decay: AdamW decoupled decay; betas: AdamW betas;
    warmup_steps: optimizer steps of linear warm-up from ``warmup_ratio * lr`` to ``lr``;
    min_lr_ratio: the cosine ends at ``min_lr_ratio * lr`` after the last training step;
    implementation: torch's AdamW kernel, ``fused`` (one kernel over all parameters, CPU and CUDA;
    ~6x faster than ``for_loop`` for the CPU default's ~300 small tensors), ``foreach`` or
    ``for_loop`` (the reference); the same update up to float rounding. ``auto``: fused, except
    under mixed precision with gradient clipping, which Lightning refuses for a fused optimizer
    (it unscales gradients inside its step): foreach there (:func:`resolve_implementation`)."""

    lr: float = 1e-4
    weight_decay: float = 0.01
    betas: tuple[float, float] = (0.9, 0.999)
    warmup_steps: int = 500
    warmup_ratio: float = 1.0 / 3.0
    min_lr_ratio: float = 1e-3
    implementation: str = "auto"

    def __post_init__(self) -> None:
        if self.lr <= 0 or self.weight_decay < 0 or self.warmup_steps < 0:
            raise ValueError(
                f"optim: need lr > 0, weight_decay >= 0, warmup_steps >= 0; got lr={self.lr}, "
                f"weight_decay={self.weight_decay}, warmup_steps={self.warmup_steps}"
            )
        if not (0 < self.warmup_ratio <= 1 and 0 <= self.min_lr_ratio <= 1):
            raise ValueError("optim: warmup_ratio must be in (0, 1] and min_lr_ratio in [0, 1]")
        if self.implementation not in (*IMPLEMENTATIONS, "auto"):
            raise ValueError(
                f"optim.implementation must be auto or one of {sorted(IMPLEMENTATIONS)}, "
                f"got {self.implementation!r}"
            )
        self.betas = tuple(self.betas)


def lr_factor(step: int, total_steps: int, cfg: OptimConfig) -> float:
    """Multiplier of ``cfg.lr`` at optimizer step ``step`` (0-based) of ``total_steps``."""
    if step < cfg.warmup_steps:
        return cfg.warmup_ratio + (1.0 - cfg.warmup_ratio) * step / cfg.warmup_steps
    span = max(total_steps - cfg.warmup_steps, 1)
    progress = min((step - cfg.warmup_steps) / span, 1.0)
    return cfg.min_lr_ratio + (1.0 - cfg.min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def resolve_implementation(implementation: str, precision: str = "32-true", clip: float | None = None) -> str:
    """The AdamW kernel ``implementation`` stands for under the trainer's ``precision`` and
    ``gradient_clip_val`` (``auto``: fused unless mixed precision meets clipping; see OptimConfig)."""
    if implementation != "auto":
        return implementation
    return "foreach" if "mixed" in str(precision) and clip else "fused"


def build_optimizer(
    model: nn.Module,
    cfg: OptimConfig,
    total_steps: int,
    precision: str = "32-true",
    clip: float | None = None,
) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LambdaLR]:
    """AdamW over the trainable parameters of ``model`` and its per-step warm-up + cosine schedule;
    ``precision`` / ``clip``: the trainer's, for ``implementation: auto``.

    Parameters whose ``.grad`` stays ``None`` (modules whose loss weight is 0) are skipped by
    AdamW, so they are neither updated nor decayed.
    """
    params = [p for p in model.parameters() if p.requires_grad]
    kernel = IMPLEMENTATIONS[resolve_implementation(cfg.implementation, precision, clip)]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay, betas=cfg.betas, **kernel)

    def factor(step: int) -> float:
        return lr_factor(step, total_steps, cfg)

    return opt, torch.optim.lr_scheduler.LambdaLR(opt, factor)
