"""The run's checkpoint callback: best-k files and ``last.ckpt`` that agree after any kill.

Lightning's ModelCheckpoint writes a new best file, deletes the one it replaces, then writes
``last.ckpt``. A kill in between leaves a ``last.ckpt`` whose recorded best file is gone and a best
file it does not know of; ``resume=true`` then keeps that stale file and saves the rerun epoch's best
as ``best-...-v1.ckpt`` beside it (or keeps pointing at the deleted file). :class:`ConsistentCheckpoint`
(1) deletes replaced files only after ``last.ckpt`` is written, so the ``last.ckpt`` on disk always
names files that exist, and (2) on resume removes the files of this callback that the resumed
checkpoint does not record (written after it by the killed run; their epochs run again) and drops
recorded files that are missing from its best-k state.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import torch
from lightning.pytorch.callbacks import ModelCheckpoint

log = logging.getLogger(__name__)


class ConsistentCheckpoint(ModelCheckpoint):
    """ModelCheckpoint (same arguments) with the write order and resume reconciliation above."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._pending: list[str] = []
        self._restored = False

    def _remove_checkpoint(self, trainer, filepath: str) -> None:
        if self.save_last:  # deferred until last.ckpt records the file that replaces it
            self._pending.append(filepath)
        else:
            super()._remove_checkpoint(trainer, filepath)

    def _save_last_checkpoint(self, trainer, monitor_candidates) -> None:
        super()._save_last_checkpoint(trainer, monitor_candidates)
        self._flush_removals(trainer)

    def _flush_removals(self, trainer) -> None:
        pending, self._pending = self._pending, []
        keep = {os.path.abspath(p) for p in (*self.best_k_models, self.last_model_path) if p}
        for path in pending:
            if os.path.abspath(path) not in keep:
                super()._remove_checkpoint(trainer, path)

    def on_train_end(self, trainer, pl_module) -> None:
        super().on_train_end(trainer, pl_module)
        self._flush_removals(trainer)

    def load_state_dict(self, state_dict: dict) -> None:
        super().load_state_dict(state_dict)
        self._restored = state_dict.get("dirpath", self.dirpath) == self.dirpath

    def on_train_start(self, trainer, pl_module) -> None:
        super().on_train_start(trainer, pl_module)
        if self._restored:
            self._reconcile(trainer)
            self._restored = False

    def _reconcile(self, trainer) -> None:
        """Make the files of ``dirpath`` and the restored best-k state agree (see the module doc)."""
        missing = [p for p in self.best_k_models if not self.file_exists(p, trainer)]
        for path in missing:
            log.warning("resume: the recorded checkpoint %s is missing; dropped from the best-k state", path)
            self.best_k_models.pop(path)
        if missing:
            self._recompute_best()
        known = {os.path.abspath(p) for p in (*self.best_k_models, self.last_model_path) if p}
        if trainer.ckpt_path:
            known.add(os.path.abspath(trainer.ckpt_path))
        prefix = (self.filename or "").split("{")[0]
        for path in sorted(Path(self.dirpath).glob(f"{prefix}*{self.FILE_EXTENSION}")):
            if os.path.abspath(path) in known or path.name.startswith(self.CHECKPOINT_NAME_LAST or "last"):
                continue
            log.warning(
                "resume: removing %s, written after the resumed checkpoint (its epoch runs again)", path
            )
            trainer.strategy.remove_checkpoint(str(path))

    def _recompute_best(self) -> None:
        best = min if self.mode == "min" else max
        worst = max if self.mode == "min" else min
        if self.best_k_models:
            self.best_model_path = best(self.best_k_models, key=self.best_k_models.get)
            self.best_model_score = self.best_k_models[self.best_model_path]
        else:
            self.best_model_path, self.best_model_score = "", None
        if self.best_k_models and len(self.best_k_models) == self.save_top_k:
            self.kth_best_model_path = worst(self.best_k_models, key=self.best_k_models.get)
            self.kth_value = self.best_k_models[self.kth_best_model_path]
        else:
            self.kth_best_model_path = ""
            self.kth_value = torch.tensor(torch.inf if self.mode == "min" else -torch.inf)
