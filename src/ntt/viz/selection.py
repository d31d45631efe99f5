"""Per-sample planning scores over a split, the worst samples, and re-running the few selected ones.

Scores are :func:`ntt.metrics.per_sample.sample_scores` (L2 up to 3 s, the box collision rate up
to 3 s and its flag; NaN without a full 3 s future).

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
from ntt.metrics.per_sample import STEPS, sample_scores
from ntt.metrics.planning import ego_agent_collisions, plan_headings
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH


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
