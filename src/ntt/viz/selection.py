"""Per-sample planning scores over a split, the worst samples, and re-running the few selected ones.

Scores follow :mod:`ntt.metrics.planning` per sample (the same primitives, so the per-sample value
of a one-sample batch equals the metric): **L2 avg up to 3 s** (ST-P3 / VAD: the mean of the 6
step errors, the metric's ``l2_3s``) and the **collision rate up to 3 s** (the fraction of the
counted steps, those where the GT ego box does not collide, at which the plan's box overlaps a GT
agent; the metric's ``col_3s`` / 100) with its flag (any colliding counted step). Only samples
with a full 3 s future are scored; the others are NaN.

The scoring pass keeps only these (N,) arrays; the pictures of the few selected samples are made
by re-collating them from the loader's dataset and running the model on that small batch
(:func:`run_samples`), so no split-wide rasters or model outputs stay in memory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn
from torch.utils.data import DataLoader, SequentialSampler

from ntt.data.dataset import raster_to_float
from ntt.metrics.planning import (
    HEADING_MIN_STEP,
    HORIZONS_S,
    STEPS_PER_SECOND,
    ego_agent_collisions,
    plan_headings,
)
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

STEPS = HORIZONS_S[-1] * STEPS_PER_SECOND  # 6 steps = 3 s


def sample_scores(
    plan: Tensor,
    batch: Mapping[str, Tensor],
    ego_length: float = EGO_LENGTH,
    ego_width: float = EGO_WIDTH,
    min_step: float = HEADING_MIN_STEP,
) -> dict[str, Tensor]:
    """Per-sample scores of ``plan`` (B, 6, 2) against ``batch`` (the collated batch contract).

    Returns (B,) tensors: ``l2`` (m, mean of the 6 step errors), ``col_rate`` (fraction in [0, 1]
    of the counted steps that collide; NaN when no step is counted), ``collided`` (bool, any
    colliding counted step), ``full`` (bool, a full 3 s future); and ``hit_steps`` (B, 6) bool,
    the colliding counted steps. ``l2`` / ``col_rate`` are NaN where ``full`` is False. Ego box
    ``ego_length`` x ``ego_width`` m, placed with the plan's headings, as in ``PlanCollision``.
    """
    gt, gt_mask = batch["ego_future"][:, :STEPS], batch["ego_future_mask"][:, :STEPS]
    plan = plan[:, :STEPS, :2].to(gt.dtype)
    full = gt_mask.bool().all(dim=-1)
    nan = torch.full_like(full, torch.nan, dtype=torch.float64)
    l2 = torch.where(full, (plan - gt[..., :2]).double().norm(dim=-1).mean(dim=-1), nan)
    valid = batch["agent_future_mask"].bool()[:, :, :STEPS] & batch["agent_mask"].bool()[..., None]
    box, fut = batch["agent_box"], batch["agent_future"][:, :, :STEPS]
    size = (ego_length, ego_width)
    plan_hit = ego_agent_collisions(plan, plan_headings(plan, min_step), box, fut, valid, *size)
    counted = ~ego_agent_collisions(gt[..., :2], gt[..., 2], box, fut, valid, *size)  # as PlanCollision
    hits = (plan_hit & counted).sum(dim=1)
    n = counted.sum(dim=1)
    rate = torch.where(full & (n > 0), hits.double() / n.clamp(min=1), nan)
    hit_steps = plan_hit & counted & full[:, None]
    return {
        "l2": l2,
        "col_rate": rate,
        "collided": hit_steps.any(dim=1),
        "full": full,
        "hit_steps": hit_steps,
    }


@dataclass(frozen=True)
class SampleScores:
    """Scores of every sample of a split, in loader order (``index`` = the dataset index).

    index (N,) int64; l2 (N,) m; col_rate (N,) in [0, 1]; collided (N,) bool; full (N,) bool;
    turning (N,) bool and command (N,) int64 are **LEAK (from the GT future)**: labels and subset
    selection only.
    """

    index: np.ndarray
    l2: np.ndarray
    col_rate: np.ndarray
    collided: np.ndarray
    full: np.ndarray
    turning: np.ndarray
    command: np.ndarray

    def __len__(self) -> int:
        return len(self.index)


def agent_hits(
    plan: Tensor, batch: Mapping[str, Tensor], ego_length: float = EGO_LENGTH, ego_width: float = EGO_WIDTH
) -> Tensor:
    """(A, 6) bool: the plan's ego box (``plan`` (1, 6, 2) of the one-sample ``batch``) overlaps GT
    agent a at step t (valid agents and steps only; no GT exclusion: that is per step, see
    :func:`sample_scores`)."""
    A = batch["agent_box"].shape[1]
    plan = plan[:, :STEPS, :2].expand(A, -1, -1)  # one "sample" per agent
    valid = batch["agent_future_mask"][0, :, :STEPS].bool() & batch["agent_mask"][0, :, None].bool()
    fut = batch["agent_future"][0, :, None, :STEPS]
    box = batch["agent_box"][0, :, None]
    return ego_agent_collisions(plan, plan_headings(plan), box, fut, valid[:, None], ego_length, ego_width)


def one_sample(batch: Mapping[str, Tensor], i: int) -> dict[str, Tensor]:
    """Sample ``i`` of a collated batch as a one-sample batch (its batched tensors sliced ``i:i+1``)."""
    return {k: v[i : i + 1] for k, v in batch.items() if torch.is_tensor(v) and v.ndim}


def to_device(batch: Mapping[str, Tensor], device: torch.device) -> dict[str, Tensor]:
    """The batch's tensors on ``device``, the raster as float32 in [0, 1] (the batch contract)."""
    return raster_to_float({k: v.to(device) if torch.is_tensor(v) else v for k, v in batch.items()})


@torch.no_grad()
def score_loader(
    module: nn.Module,
    loader: DataLoader,
    ego_length: float = EGO_LENGTH,
    ego_width: float = EGO_WIDTH,
    max_batches: int | None = None,
    progress: Callable[[Iterable], Iterable] | None = None,
) -> SampleScores:
    """Run ``module`` (``forward(batch) -> outputs`` with ``plan``) over ``loader`` (unshuffled, so
    that the running index is the dataset index) and score every sample; ``max_batches`` limits the
    pass, ``progress`` wraps the batch iterator (e.g. a rich progress bar)."""
    if not isinstance(loader.sampler, SequentialSampler):
        raise ValueError("score_loader needs an unshuffled loader (its order gives the sample indices)")
    device = next(module.parameters()).device
    parts: dict[str, list[np.ndarray]] = {}
    start = 0
    batches = progress(loader) if progress is not None else loader
    for b, batch in enumerate(batches):
        if max_batches is not None and b >= max_batches:
            break
        batch = to_device(batch, device)
        outputs = module(batch)
        if "plan" not in outputs:
            raise ValueError("the module gives no plan (a perception checkpoint? pass planner=<name>)")
        scores = sample_scores(outputs["plan"], batch, ego_length, ego_width)
        del scores["hit_steps"]
        scores["turning"] = batch["turning"].bool()  # LEAK (from GT future): label / selection only
        scores["command"] = batch["command"]  # LEAK (from GT future): label only
        n = len(scores["l2"])
        scores["index"] = torch.arange(start, start + n)
        start += n
        for k, v in scores.items():
            parts.setdefault(k, []).append(v.cpu().numpy())
    if not parts:
        raise ValueError("the loader gave no batch to score")
    return SampleScores(**{k: np.concatenate(v) for k, v in parts.items()})


def worst_indices(score: np.ndarray, k: int, tiebreak: np.ndarray | None = None) -> np.ndarray:
    """Positions of the ``k`` largest finite values of ``score`` (N,), worst first; equal scores
    are ordered by ``tiebreak`` (N,) (larger first), then by position. NaN never counts."""
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    score = np.asarray(score, np.float64)
    tie = np.zeros_like(score) if tiebreak is None else np.nan_to_num(np.asarray(tiebreak, np.float64))
    order = np.lexsort((np.arange(len(score)), -tie, -np.nan_to_num(score, nan=-np.inf)))
    return np.array([j for j in order if np.isfinite(score[j])][:k], dtype=np.int64)


def gather_samples(loader: DataLoader, indices: Sequence[int]) -> dict[str, Tensor]:
    """The samples ``indices`` of the loader's dataset collated into one CPU batch (raster float)."""
    if len(indices) == 0:
        raise ValueError("gather_samples: no indices")
    return raster_to_float(loader.collate_fn([loader.dataset[int(i)] for i in indices]))


@torch.no_grad()
def run_samples(module: nn.Module, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """``module``'s outputs for a (small, gathered) ``batch``, moved to the CPU."""
    device = next(module.parameters()).device
    out = module(to_device(batch, device))
    return {k: v.detach().cpu() for k, v in out.items() if torch.is_tensor(v)}
