"""The value a hyper-parameter search optimises: ``optimized_metric`` of the run config
(``conf/train.yaml``; ``conf/hparams_search`` sets it), one number per training run.

It names a validation metric as logged (``val/<...>``, e.g. ``val/all/target_miss``) and means
that metric's value after the **last validation epoch** of ``fit``; or ``<monitor>_best`` for the
checkpoint callback's monitor (e.g. ``val/loss_best``): the **best checkpoint's** value, the
best monitored value of the run. The test split is never optimised on.

* :func:`check_optimized_metric` refuses, before training, a key of another split and a ``_best``
  of a metric the checkpoint callback does not monitor;
* :class:`OptimizedMetricCheck` stops the run at its first validation when the key was not logged
  there (a typo costs one epoch per trial, not a whole search);
* :func:`best_metrics` gives ``<monitor>_best`` after ``fit``, :func:`optimized_value` the value.

Each failure is a ``ValueError`` whose one line lists the validation keys that were logged.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping

import lightning.pytorch as pl

BEST = "_best"
SPLIT = "val/"


def check_optimized_metric(name: str, monitor: str | None) -> None:
    """ValueError unless ``name`` is a validation key, or ``<monitor>_best`` of the checkpoint
    callback's ``monitor`` (None: no checkpoint callback)."""
    if not name.startswith(SPLIT):
        raise ValueError(
            f"optimized_metric={name}: a search optimises a validation metric ({SPLIT}...), never "
            "the training loss or the test split"
        )
    if name.endswith(BEST) and name.removesuffix(BEST) != monitor:
        raise ValueError(
            f"optimized_metric={name}: only the checkpoint monitor has a best value "
            f"({monitor}{BEST}); {name.removesuffix(BEST)} gives the last validation epoch's value"
        )


def not_logged(name: str, metrics: Mapping[str, object]) -> str:
    """The one-line message of an ``optimized_metric`` the run did not log: the closest logged
    keys, then every validation key it did log."""
    keys = sorted(k for k in metrics if k.startswith(SPLIT))
    close = difflib.get_close_matches(name, keys, n=3)
    hint = f" (closest: {', '.join(close)})" if close else ""
    logged = ", ".join(keys) or "none"
    return f"optimized_metric={name} was not logged{hint}; the logged validation metrics: {logged}"


def best_metrics(trainer: pl.Trainer) -> dict[str, float]:
    """``{<monitor>_best: the best checkpoint's monitored value}``, or ``{}`` when the checkpoint
    callback kept none (no validation, no monitor, checkpointing off as under ``fast_dev_run``)."""
    ckpt = trainer.checkpoint_callback
    score = getattr(ckpt, "best_model_score", None)
    monitor = getattr(ckpt, "monitor", None)
    return {f"{monitor}{BEST}": float(score)} if monitor and score is not None else {}


def optimized_value(name: str, metrics: Mapping[str, float]) -> float:
    """``metrics[name]`` (the metrics after ``fit`` with :func:`best_metrics`); ValueError when it
    is missing or not finite (a sweeper cannot rank NaN)."""
    if name not in metrics:
        raise ValueError(not_logged(name, metrics))
    value = float(metrics[name])
    if not math.isfinite(value):
        raise ValueError(
            f"optimized_metric={name} is {value}: nothing was counted (no validation sample it applies to)"
        )
    return value


class OptimizedMetricCheck(pl.Callback):
    """ValueError at the end of a validation of ``fit`` (not the sanity check) that did not log
    ``name`` (for ``<monitor>_best``: the monitor)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def on_validation_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not trainer.sanity_checking and self.name.removesuffix(BEST) not in trainer.callback_metrics:
            raise ValueError(not_logged(self.name, trainer.callback_metrics))
