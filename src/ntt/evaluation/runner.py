"""The evaluation loop: a model (or rule-based planner) over a data loader into EvalSuites.

Outside Lightning on purpose: the same loop serves ``ntt-eval``, the navigation-robustness sweep,
``ntt-viz`` and ``scripts/reproduce_paper.py``, and it is a plain ``torch.inference_mode`` pass
(no trainer start-up per evaluation). The model sees the batch's navigation path, perturbed when a
:class:`~ntt.planning.nav_perturb.NavPerturbation` is given; the heading metric is always
judged against the CLEAN path. Besides the model, each evaluation scores the reference plans
(:data:`ntt.planning.REFERENCE_PLANS`: ``const_vel``) on the same samples.

Several perturbations in one pass (:func:`evaluate_perturbations`): the scene (encoder, map and
agent decoders) does not read the navigation path, so it is computed once per batch and only the
planner runs per perturbation (tested equal to separate passes).

With ``per_sample=True`` the result also keeps each plan's per-sample scores
(:func:`ntt.metrics.per_sample.sample_scores` with the suite's ego box: ``l2``, ``col_rate``) and
each sample's subset membership (``in_<subset>`` for the suite's subsets; ``turning`` and the
command subsets are LEAK, from the GT future: selection only), in loader order, for paired
comparisons (:mod:`ntt.evaluation.paired`).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from torch import Tensor, nn

from ntt.data.dataset import raster_to_float
from ntt.metrics.per_sample import sample_scores
from ntt.metrics.subsets import subset_masks
from ntt.metrics.suite import EvalSuite
from ntt.model.ntt_model import NTTModel
from ntt.planning import CONST_VEL, REFERENCE_PLANS
from ntt.planning.nav_perturb import NavPerturbation, perturb_batch

MODEL = "model"  # result key of the evaluated model


@dataclass
class EvalResult:
    """Metrics (``<subset>/<metric>``) of the model and of each reference plan, plus the cost."""

    metrics: dict[str, dict[str, float]]  # MODEL / reference name -> metrics
    samples: int  # samples evaluated
    seconds: float  # wall time of the loop (loading + model + metrics; shared by a joint pass)
    scores: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # per_sample: name -> key -> (N,)

    @property
    def samples_per_s(self) -> float:
        return self.samples / self.seconds if self.seconds > 0 else float("nan")


def _to(batch: dict[str, Tensor], device: torch.device) -> dict[str, Tensor]:
    return {k: v.to(device, non_blocking=True) if isinstance(v, Tensor) else v for k, v in batch.items()}


def _perturbed(batch: dict[str, Tensor], p: NavPerturbation | None) -> dict[str, Tensor]:
    return batch if p is None else perturb_batch(batch, p)


def _outputs(module: nn.Module, batches: list[dict[str, Tensor]]) -> list[dict[str, Tensor]]:
    """Model outputs for each of ``batches`` (the same samples, other navigation paths): the scene
    once and the planner per batch when ``module.model`` is an NTTModel with a planner, else one
    full forward each."""
    model = getattr(module, "model", None)
    if len(batches) == 1 or not isinstance(model, NTTModel) or model.planner is None:
        return [module(b) for b in batches]
    if hasattr(module, "check_batch"):
        module.check_batch(batches[0])  # a perturbation keeps the path's shape
    scene = model(batches[0], run_planner=False)
    return [{**scene, **model.planner(dict(scene), b)} for b in batches]


def _scores(
    plan: Tensor, batch: dict[str, Tensor], suite: EvalSuite, masks: dict[str, Tensor]
) -> dict[str, Tensor]:
    """Per-sample ``l2`` / ``col_rate`` (B,) of ``plan`` (B, k, 2) and ``in_<subset>`` (B,) bool
    from the batch's subset ``masks``."""
    c = suite.config
    s = sample_scores(plan, batch, c["ego_length"], c["ego_width"], c["min_step"])
    return {"l2": s["l2"], "col_rate": s["col_rate"], **{f"in_{k}": v for k, v in masks.items()}}


def _stack(parts: list[dict[str, Tensor]]) -> dict[str, np.ndarray]:
    return {k: torch.cat([p[k] for p in parts]).cpu().numpy() for k in parts[0]} if parts else {}


@torch.inference_mode()
def evaluate_perturbations(
    module: nn.Module,
    loader: Iterable[dict[str, Tensor]],
    suites: Sequence[tuple[NavPerturbation | None, EvalSuite]],
    references: Iterable[str] = (CONST_VEL,),
    device: str | torch.device = "cpu",
    progress: bool = True,
    description: str = "eval",
    reset: bool = True,
    per_sample: bool = False,
) -> list[EvalResult]:
    """One pass of ``module`` (``forward(batch) -> outputs``, e.g. an NTTLitModule) over ``loader``
    feeding one suite per navigation perturbation (None: the clean path); a result per entry.

    Each suite is reset first (``reset=False`` accumulates over several calls, e.g. the folds of a
    cross-validation, each with its own model; reference suites are per call). Each reference plan
    gets a planning-only copy of its suite (``suite.planning_only()``: no perception or target
    metrics) fed with the reference plan alone. Batches may carry ``raster`` as uint8 (the data
    module's loaders do). ``per_sample``: also keep the per-sample scores (module docstring).
    """
    device = torch.device(device)
    module = module.to(device).eval()
    references = tuple(references)
    unknown = sorted(set(references) - set(REFERENCE_PLANS))
    if unknown:
        raise ValueError(f"unknown reference plans {unknown}; choose from {sorted(REFERENCE_PLANS)}")
    groups = [{MODEL: suite, **{name: suite.planning_only() for name in references}} for _, suite in suites]
    for group in groups:
        for name, s in group.items():
            if reset or name != MODEL:
                s.reset()
            s.to(device)
    total = len(loader) if hasattr(loader, "__len__") else None
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    stores: list[dict[str, list[dict[str, Tensor]]]] = [{n: [] for n in g} for g in groups]
    samples, start = 0, time.perf_counter()
    with Progress(*columns, disable=not progress) as bar:
        task = bar.add_task(description, total=total)
        for batch in loader:
            batch = raster_to_float(_to(batch, device))
            clean = batch["nav_path"]
            batches = [_perturbed(batch, p) for p, _ in suites]
            for b, outputs, group, store in zip(
                batches, _outputs(module, batches), groups, stores, strict=True
            ):
                plans = {MODEL: outputs, **{name: {"plan": REFERENCE_PLANS[name](b)} for name in references}}
                masks = subset_masks(b, group[MODEL].subsets) if per_sample else {}
                for name, out in plans.items():
                    group[name].update(out, b, reference_nav=clean)
                    if per_sample:
                        store[name].append(_scores(out["plan"], b, group[name], masks))
            samples += int(batch["ego_future"].shape[0])
            bar.advance(task)
    seconds = time.perf_counter() - start
    return [
        EvalResult(
            {n: s.compute() for n, s in group.items()},
            samples,
            seconds,
            {n: _stack(p) for n, p in store.items()} if per_sample else {},
        )
        for group, store in zip(groups, stores, strict=True)
    ]


def evaluate(
    module: nn.Module,
    loader: Iterable[dict[str, Tensor]],
    suite: EvalSuite,
    perturbation: NavPerturbation | None = None,
    references: Iterable[str] = (CONST_VEL,),
    device: str | torch.device = "cpu",
    progress: bool = True,
    description: str = "eval",
    reset: bool = True,
    per_sample: bool = False,
) -> EvalResult:
    """:func:`evaluate_perturbations` with one suite (and one navigation perturbation or none)."""
    return evaluate_perturbations(
        module, loader, [(perturbation, suite)], references, device, progress, description, reset, per_sample
    )[0]
