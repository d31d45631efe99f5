"""``ntt-train``: train one stage (perception or end to end) from the Hydra config ``conf/train.yaml``.

    ntt-train experiment=quickstart
    ntt-train experiment=table1_ntt init_from=logs/train/perception_seed0/checkpoints/last.ckpt
    ntt-train experiment=quickstart resume=true          # continue a killed run in the same dir
    ntt-train -m experiment=quickstart model/planner=ntt,no_target,vad seed=0,1
    ntt-train -m hparams_search=target experiment=quickstart init_from=...   # an Optuna search

Every job writes into its own deterministic run directory (``conf/hydra/default.yaml``): the
resolved config (``.hydra/config.yaml`` and ``checkpoints/config.yaml``), checkpoints, logs, and
one row of the results table (``results.csv`` / ``results.md``, in the sweep dir for ``-m``).
``resume=true`` keeps the run's metrics.csv history; resuming a finished run trains nothing and
adds no row. A failed job of a multirun gets a ``status=failed`` row with its error, and the sweep
goes on (:mod:`ntt.cli.errors`). A job returns the value of ``optimized_metric`` (a validation
metric, :mod:`ntt.lit.optimized_metric`) to the sweeper, and its row has that column.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import hydra
import lightning.pytorch as pl
from hydra.core.hydra_config import HydraConfig
from lightning.pytorch.loggers import Logger, WandbLogger
from omegaconf import DictConfig, OmegaConf

from ntt.cli.errors import ntt_main, one_line
from ntt.lit.checkpoint import Progress, init_from, read_checkpoint, resolve_resume
from ntt.lit.config import adapt_to_planner, check_config, plain
from ntt.lit.csv_logger import ResumableCSVLogger
from ntt.lit.logging import append_results, is_table_metric, results_dir, wandb_run_id
from ntt.lit.module import NTTLitModule
from ntt.lit.optimized_metric import OptimizedMetricCheck, best_metrics, optimized_value

log = logging.getLogger(__name__)


def build_loggers(cfg: DictConfig, run_dir: Path, resumed: Progress | None = None) -> list[Logger]:
    """Instantiate every logger of ``cfg.logger``; wandb gets the run directory's stored id, the
    CSV logger of a resumed run keeps the rows logged before the checkpoint."""
    loggers = []
    for name, spec in (cfg.get("logger") or {}).items():
        if spec is None:
            continue
        extra = {"id": wandb_run_id(run_dir)} if name == "wandb" else {}
        logger = hydra.utils.instantiate(spec, **extra)
        if resumed is not None and isinstance(logger, ResumableCSVLogger):
            logger.resume_at(resumed.log_step)
        loggers.append(logger)
    return loggers


def job_identity(cfg: DictConfig) -> dict[str, Any]:
    """The first columns of a results-table row: which run of which config."""
    overrides = HydraConfig.get().overrides.task if HydraConfig.initialized() else []
    return {
        "run": cfg.run_name,
        "stage": cfg.stage.name,
        "planner": str(OmegaConf.select(cfg, "model.planner._target_", default="none")).rsplit(".", 1)[-1],
        "seed": cfg.seed,
        "overrides": " ".join(overrides),
    }


def results_row(cfg: DictConfig, trainer: pl.Trainer, metrics: dict[str, float]) -> dict[str, Any]:
    """One results-table row: the job's identity, its best checkpoint, its final metrics and the
    value of ``optimized_metric`` (ValueError when it was not logged)."""
    ckpt = trainer.checkpoint_callback
    row = {**job_identity(cfg), "status": "ok", "best_ckpt": getattr(ckpt, "best_model_path", "") or ""}
    row.update({k: round(v, 6) for k, v in sorted(metrics.items()) if is_table_metric(k)})
    if cfg.optimized_metric is not None:
        value = optimized_value(cfg.optimized_metric, metrics | best_metrics(trainer))
        row[cfg.optimized_metric] = round(value, 6)
    return row


def train(cfg: DictConfig) -> dict[str, float]:
    """Check the config, build data / module / trainer, fit (and test); return the final metrics
    (with ``<monitor>_best``, the best checkpoint's monitored value)."""
    adapt_to_planner(cfg)
    check_config(cfg)
    pl.seed_everything(int(cfg.seed), workers=True)
    run_dir = Path(cfg.paths.output_dir)
    ckpt_dir = (
        Path(cfg.callbacks.model_checkpoint.dirpath) if cfg.get("callbacks") else run_dir / "checkpoints"
    )
    ckpt_path = resolve_resume(cfg.resume, ckpt_dir) if cfg.train else None
    resumed = Progress.of(read_checkpoint(ckpt_path)) if ckpt_path else None
    if resumed is not None and resumed.finished(cfg.trainer.get("max_epochs"), cfg.trainer.get("max_steps")):
        log.warning(
            "resume: %s has finished (%d epochs, max_epochs=%s): nothing to train, no results row "
            "added; raise trainer.max_epochs to train on",
            ckpt_path,
            resumed.epochs,
            cfg.trainer.get("max_epochs"),
        )
        return {}

    datamodule = hydra.utils.instantiate(cfg.data)
    module = NTTLitModule.from_config(cfg)
    if cfg.init_from is not None and ckpt_path is None:
        init_from(module, cfg.init_from, strict=bool(cfg.get("init_from_strict", True)))
    callbacks = [hydra.utils.instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c is not None]
    if cfg.optimized_metric is not None:
        callbacks.append(OptimizedMetricCheck(cfg.optimized_metric))
    loggers = build_loggers(cfg, run_dir, resumed)
    trainer: pl.Trainer = hydra.utils.instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)

    if trainer.is_global_zero:
        ckpt_dir.mkdir(parents=True, exist_ok=True)
        (ckpt_dir / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(plain(cfg))))
    if cfg.train:
        trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path, weights_only=True)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    if cfg.test:
        best = getattr(trainer.checkpoint_callback, "best_model_path", "") or None
        trainer.test(module, datamodule=datamodule, ckpt_path=best if cfg.train else None, weights_only=True)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    row = results_row(cfg, trainer, metrics)
    if not any(is_table_metric(k) for k in row):
        log.warning("no validation / test metric was logged: no results row added")
    elif trainer.is_global_zero:
        path = append_results(results_dir(run_dir), row)
        log.info("results table: %s", path)
    if any(isinstance(lg, WandbLogger) for lg in loggers):
        import wandb

        wandb.finish()
    return metrics | best_metrics(trainer)


def record_failure(cfg: DictConfig, err: BaseException) -> None:
    """The results-table row of a failed multirun job: its identity, ``status=failed`` and the error."""
    append_results(
        results_dir(Path(cfg.paths.output_dir)),
        {**job_identity(cfg), "status": "failed", "error": one_line(err)},
    )


@ntt_main("train", on_failure=record_failure)
def main(cfg: DictConfig) -> float | None:
    """Entry point; returns the value of ``optimized_metric`` (for a sweeper), None when it is null."""
    metrics = train(cfg)
    return None if cfg.optimized_metric is None else optimized_value(cfg.optimized_metric, metrics)


if __name__ == "__main__":
    main()
