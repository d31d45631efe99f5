"""Training throughput as the loop sees it: samples per second between the ends of consecutive
training batches (data loading, forward, loss terms, backward, optimizer step, logging and the
progress bar: everything a step costs), so that the number is the one a user waits on."""

from __future__ import annotations

import logging
import statistics
import time

import lightning.pytorch as pl

log = logging.getLogger(__name__)


class TrainingThroughput(pl.Callback):
    """Logs ``train/samples_per_s`` at the end of every training epoch: the median over the
    epoch's steps of batch size / step wall time, leaving out the first ``warmup`` steps of the
    epoch (one-off kernel and allocator set-up, the first batch of the loader). The epoch's step
    times also go to the console log (median, and the step count they cover)."""

    def __init__(self, warmup: int = 5):
        if warmup < 0:
            raise ValueError(f"TrainingThroughput: warmup must be >= 0, got {warmup}")
        self.warmup = warmup
        self._last: float | None = None
        self._rates: list[float] = []

    def on_train_epoch_start(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        self._last, self._rates = None, []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        now = time.perf_counter()
        if self._last is not None and batch_idx > self.warmup:
            self._rates.append(batch["ego_future"].shape[0] / (now - self._last))
        self._last = now

    def on_train_epoch_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not self._rates:
            return
        rate = statistics.median(self._rates)
        pl_module.log("train/samples_per_s", rate, on_step=False, on_epoch=True, batch_size=1)
        log.info(
            "epoch %d: %.1f training samples/s (median of %d steps after %d warm-up steps)",
            trainer.current_epoch,
            rate,
            len(self._rates),
            self.warmup,
        )
