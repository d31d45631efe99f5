"""The CSV logger of a run that may be resumed: ``<run dir>/csv/metrics.csv`` keeps its history.

Lightning's CSVLogger deletes an existing ``metrics.csv`` when it starts, so ``resume=true`` used to
lose every row before the kill. :class:`ResumableCSVLogger` told where the resumed checkpoint stands
(:meth:`ResumableCSVLogger.resume_at`) keeps the rows logged before it and appends the rest; the
rows logged after the checkpoint (the part of the killed run that the resumed one runs again) are
dropped, so no epoch appears twice. Rows are flushed at every checkpoint, so a kill loses none of
the rows the checkpoint covers.
"""

from __future__ import annotations

import csv

from lightning.fabric.loggers.logger import rank_zero_experiment
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter


class _KeepingWriter(ExperimentWriter):
    """ExperimentWriter that keeps the rows of an existing ``metrics.csv`` logged at a logger step
    below ``keep_before`` (None: Lightning's fresh file)."""

    def __init__(self, log_dir: str, keep_before: int | None):
        self.keep_before = keep_before
        super().__init__(log_dir=log_dir)

    def _check_log_dir_exists(self) -> None:
        if self.keep_before is None or not self._fs.isfile(self.metrics_file_path):
            super()._check_log_dir_exists()
            return
        with self._fs.open(self.metrics_file_path, "r", newline="") as f:
            reader = csv.DictReader(f)
            keys = list(reader.fieldnames or [])
            rows = [r for r in reader if r.get("step") and int(float(r["step"])) < self.keep_before]
        with self._fs.open(self.metrics_file_path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys)
            writer.writeheader()
            writer.writerows(rows)
        self.metrics_keys = keys  # later rows with new keys rewrite the header (Lightning's save)


class ResumableCSVLogger(CSVLogger):
    """CSVLogger (same arguments) whose ``metrics.csv`` survives ``resume``: see the module doc."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._keep_before: int | None = None

    def resume_at(self, step: int) -> None:
        """Keep the rows logged at logger steps below ``step`` (the checkpoint's step counter,
        :attr:`ntt.lit.checkpoint.Progress.log_step`); call before anything is logged."""
        if self._experiment is not None:
            raise RuntimeError("resume_at must be called before the logger writes")
        self._keep_before = int(step)

    @property
    @rank_zero_experiment
    def experiment(self) -> ExperimentWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _KeepingWriter(self.log_dir, self._keep_before)
        return self._experiment

    def after_save_checkpoint(self, checkpoint_callback) -> None:
        self.save()
