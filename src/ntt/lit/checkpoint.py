"""Checkpoint plumbing: warm start (``init_from``), resume resolution, the config saved beside.

* ``init_from=path.ckpt`` (stage 2 from a stage-1 checkpoint) copies the matching weights into a
  fresh module non-strictly and reports missing / unexpected / shape-mismatched keys; optimizer,
  schedule and epoch start fresh.
* ``resume=true`` continues from ``<run dir>/checkpoints/last.ckpt`` (weights, optimizer,
  schedule, loops, callbacks); ``resume=/path/to.ckpt`` from that file.
"""

from __future__ import annotations

import logging
import pickle
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torch import nn

log = logging.getLogger(__name__)

LAST = "last.ckpt"


@dataclass
class InitReport:
    """Keys of an ``init_from`` load: loaded, missing (kept at init), unexpected (ignored),
    mismatched (same name, other shape; kept at init)."""

    loaded: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    unexpected: list[str] = field(default_factory=list)
    mismatched: list[str] = field(default_factory=list)


class CheckpointError(ValueError):
    """A file that is not a usable checkpoint; ``str(err)`` starts with the file's path."""


def read_checkpoint(path: str | Path) -> dict:
    """``torch.load`` a Lightning checkpoint on CPU with ``weights_only=True`` (tensors and plain
    values only: nothing of the file is executed). CheckpointError naming ``path`` when it is
    missing, a directory, not a torch file (text, truncated, holding other Python objects) or a
    torch file without a ``state_dict`` mapping."""
    path = Path(path)
    if path.is_dir():
        inside = [p for p in (path / "checkpoints" / LAST, path / LAST) if p.is_file()]
        hint = f" (did you mean {inside[0]}?)" if inside else ""
        raise CheckpointError(f"{path}: is a directory, not a checkpoint file{hint}")
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        refused = re.search(r"Unsupported global: GLOBAL (\S+)", str(err))
        if refused is None:
            raise CheckpointError(f"{path}: not a torch checkpoint (the unpickler stopped at junk)") from err
        raise CheckpointError(
            f"{path}: holds a Python object ({refused.group(1)}) beyond tensors and plain values; "
            "checkpoints are loaded with weights_only=True, not one of ntt-train (refused)"
        ) from err
    except Exception as err:  # noqa: BLE001  (torch raises KeyError, EOFError, RuntimeError ... for junk)
        raise CheckpointError(
            f"{path}: not a torch checkpoint, or a truncated one ({type(err).__name__}: {_first_line(err)})"
        ) from err
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), Mapping):
        raise CheckpointError(f"{path}: a torch file without a state_dict: not a Lightning checkpoint")
    return ckpt


def _first_line(err: BaseException) -> str:
    return (str(err).strip().splitlines() or [""])[0][:200]


def init_from(module: nn.Module, path: str | Path) -> InitReport:
    """Load the ``state_dict`` of checkpoint ``path`` into ``module`` non-strictly and log the report."""
    state = read_checkpoint(path)["state_dict"]
    own = module.state_dict()
    report = InitReport()
    usable = {}
    for k, v in state.items():
        if k not in own:
            report.unexpected.append(k)
        elif own[k].shape != v.shape:
            report.mismatched.append(k)
        else:
            usable[k] = v
            report.loaded.append(k)
    report.missing = [k for k in own if k not in state]
    module.load_state_dict(usable, strict=False)
    log.info("init_from %s: %d tensors loaded", path, len(report.loaded))
    for name in ("missing", "unexpected", "mismatched"):
        keys = getattr(report, name)
        if keys:
            log.warning("init_from: %d %s keys: %s", len(keys), name, ", ".join(keys))
    return report


def resolve_resume(resume: bool | str | None, ckpt_dir: str | Path) -> str | None:
    """The checkpoint to resume from: None (fresh start), ``ckpt_dir/last.ckpt`` for ``True``,
    or the given path. ValueError if that file does not exist. A fresh start (``resume`` false)
    into a run directory that already holds ``last.ckpt`` is refused: it would overwrite it."""
    last = Path(ckpt_dir) / LAST
    if resume in (None, False):
        if last.is_file():
            raise ValueError(
                f"{last} exists: pass resume=true to continue that run, or choose another run "
                "directory (run_name / seed / paths.log_dir)"
            )
        return None
    path = last if resume is True else Path(str(resume))
    if not path.is_file():
        raise ValueError(f"resume: checkpoint not found: {path}")
    return str(path)
