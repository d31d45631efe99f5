"""Checkpoint plumbing: reading a checkpoint file, warm start (``init_from``), resume resolution.

* ``init_from=path.ckpt`` (stage 2 from a stage-1 checkpoint) copies the checkpoint's weights into
  a fresh module; optimizer, schedule and epoch start fresh. Strict by default: a tensor of another
  shape, or a missing / unexpected key outside the planner (the part a stage-2 config may change),
  is an error naming the keys; ``init_from_strict=false`` loads only the matching tensors.
* ``resume=true`` continues from ``<run dir>/checkpoints/last.ckpt`` (weights, optimizer,
  schedule, loops, callbacks); ``resume=/path/to.ckpt`` from that file.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

log = logging.getLogger(__name__)

LAST = "last.ckpt"
PLANNER = "model.planner."  # keys a stage-2 planner may have that the stage-1 checkpoint lacks, and back
SHOWN = 6  # keys named in an error message


@dataclass
class InitReport:
    """Keys of an ``init_from`` load: loaded, missing (kept at init), unexpected (ignored),
    mismatched (same name, other shape; kept at init, described as ``key: checkpoint [..] vs model [..]``)."""

    loaded: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    unexpected: list[str] = field(default_factory=list)
    mismatched: list[str] = field(default_factory=list)


class CheckpointError(ValueError):
    """A file that is not a usable checkpoint (the message names it)."""


def read_checkpoint(path: str | Path) -> dict:
    """``torch.load`` a Lightning checkpoint on CPU with ``weights_only=True`` (tensors and plain
    values only: nothing of the file is executed). CheckpointError with one line naming ``path``
    when it is missing, a directory, not a torch file (text, junk, truncated), a torch file holding
    other Python objects, or one without a ``state_dict`` mapping."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint not found: {path}")
    if not path.is_file():
        inside = [p for p in (path / "checkpoints" / LAST, path / LAST) if p.is_file()]
        hint = f" (did you mean {inside[0]}?)" if inside else ""
        raise CheckpointError(f"not a checkpoint file: {path} is a directory{hint}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001  (junk raises KeyError, EOFError, RuntimeError, UnpicklingError ...)
        refused = re.search(r"Unsupported global: GLOBAL (\S+)", str(err))
        cause = (
            f"it holds a Python object ({refused.group(1)}) that weights_only=True refuses to load"
            if refused
            else "truncated or not a torch file"
        )
        first = f"{type(err).__name__}: " + (str(err).strip().splitlines() or [""])[0][:200]
        raise CheckpointError(
            f"not a readable checkpoint ({cause}): {path}" + ("" if refused else f": {first}")
        ) from None
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), Mapping):
        raise CheckpointError(f"not a Lightning checkpoint (no state_dict): {path}")
    return ckpt


def _shape(t: torch.Tensor) -> str:
    return "[" + ", ".join(str(s) for s in t.shape) + "]"


def _named(keys: list[str]) -> str:
    more = f" (+{len(keys) - SHOWN} more)" if len(keys) > SHOWN else ""
    return ", ".join(keys[:SHOWN]) + more


def compare_state(own: dict[str, torch.Tensor], state: dict[str, torch.Tensor]) -> InitReport:
    """Sort the checkpoint's ``state`` keys against the module's ``own`` (no loading)."""
    report = InitReport()
    for k, v in state.items():
        if k not in own:
            report.unexpected.append(k)
        elif own[k].shape != v.shape:
            report.mismatched.append(f"{k}: checkpoint {_shape(v)} vs model {_shape(own[k])}")
        else:
            report.loaded.append(k)
    report.missing = [k for k in own if k not in state]
    return report


def strict_problems(report: InitReport) -> list[str]:
    """What a strict ``init_from`` refuses: shape mismatches, missing or unexpected keys outside
    the planner (a perception checkpoint's planner was never trained: another planner, or the same
    planner with other input features, starts fresh; the log lists its keys)."""
    problems = []
    mismatched = [k for k in report.mismatched if not k.startswith(PLANNER)]
    if mismatched:
        problems.append(f"{len(mismatched)} tensors of another shape ({_named(mismatched)})")
    for name in ("missing", "unexpected"):
        keys = [k for k in getattr(report, name) if not k.startswith(PLANNER)]
        if keys:
            problems.append(f"{len(keys)} {name} keys outside the planner ({_named(keys)})")
    return problems


def init_from(module: nn.Module, path: str | Path, strict: bool = True) -> InitReport:
    """Load the ``state_dict`` of checkpoint ``path`` into ``module`` and log the report. ``strict``:
    ValueError naming the keys when :func:`strict_problems` finds any (e.g. a checkpoint of another
    model size), nothing loaded; otherwise only the matching tensors are loaded."""
    state = read_checkpoint(path)["state_dict"]
    report = compare_state(module.state_dict(), state)
    problems = strict_problems(report)
    if strict and problems:
        raise ValueError(
            f"init_from {path}: the checkpoint does not fit this model: {'; '.join(problems)}. "
            "Pass init_from_strict=false to load only the matching tensors"
        )
    module.load_state_dict({k: state[k] for k in report.loaded}, strict=False)
    log.info("init_from %s: %d tensors loaded", path, len(report.loaded))
    for name in ("missing", "unexpected", "mismatched"):
        keys = getattr(report, name)
        if keys:
            log.warning("init_from: %d %s keys: %s", len(keys), name, ", ".join(keys))
    return report


@dataclass(frozen=True)
class Progress:
    """Where a Lightning checkpoint stands: training epochs run (``processed``, as Lightning's fit
    loop counts them when it decides whether to stop), optimizer steps, and the loggers' step
    counter (the ``step`` column of metrics.csv)."""

    epochs: int
    global_step: int
    log_step: int

    @classmethod
    def of(cls, ckpt: dict) -> Progress:
        fit = ckpt.get("loops", {}).get("fit_loop", {})
        epochs = fit.get("epoch_progress", {}).get("current", {}).get("processed", int(ckpt["epoch"]) + 1)
        step = int(ckpt["global_step"])
        log_step = fit.get("epoch_loop.state_dict", {}).get("_batches_that_stepped", step)
        return cls(int(epochs), step, int(log_step))

    def finished(self, max_epochs: int | None, max_steps: int | None = -1) -> bool:
        """Whether a fit with these limits (Lightning's defaults for None) has nothing left to do."""
        max_steps = -1 if max_steps is None else int(max_steps)
        if max_epochs is None:
            max_epochs = 1000 if max_steps == -1 else -1
        return (max_steps != -1 and self.global_step >= max_steps) or (
            max_epochs != -1 and self.epochs >= int(max_epochs)
        )


def resolve_resume(resume: bool | str | None, ckpt_dir: str | Path) -> str | None:
    """The checkpoint to resume from: None (fresh start), ``ckpt_dir/last.ckpt`` for ``True``,
    or the given path; ValueError (:func:`read_checkpoint`) when that is not a readable
    checkpoint. A fresh start (``resume`` false) into a run directory that already holds
    ``last.ckpt`` is refused: it would overwrite it."""
    last = Path(ckpt_dir) / LAST
    if resume in (None, False):
        if last.is_file():
            raise ValueError(
                f"{last} exists: pass resume=true to continue that run, or choose another run "
                "directory (run_name / seed / paths.log_dir)"
            )
        return None
    path = last if resume is True else Path(str(resume))
    try:
        read_checkpoint(path)
    except ValueError as err:
        raise ValueError(f"resume: {err}") from None
    return str(path)
