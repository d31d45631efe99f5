"""The LightningModule of both training stages (perception, end to end).

One module, two stages: the stage config sets the loss-group weights and whether the planner runs
(``run_planner``; False in the perception stage, so the planner's parameters get no gradient).
Validation / test compute the objective (``<split>/loss``) and, when the planner runs, an
:class:`~ntt.metrics.suite.EvalSuite` (the one metric path of ``ntt-eval``, here in the smaller
configuration of ``conf/suite/val.yaml``: by default planning metrics on the subsets ``all`` and
``turning``; **the turning flag is derived from the GT future: a LEAK used only to select the
Table 3 subset**, never as a model input), logged as ``<split>/<subset>/<metric>``, e.g.
``val/all/l2_stp3_avg``. The same planning metrics, on the same samples, are logged for each
reference plan of :data:`ntt.planning.REFERENCE_PLANS` under ``<split>/<name>/<subset>/<metric>``
(``val/const_vel/all/l2_stp3_avg``; it reads only the ego's past).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import hydra
import lightning.pytorch as pl
import torch
from omegaconf import DictConfig, OmegaConf
from torch import Tensor, nn

from ntt.lit.config import plain
from ntt.lit.objective import Objective
from ntt.lit.optim import OptimConfig, build_optimizer
from ntt.metrics.suite import EvalSuite
from ntt.planning import REFERENCE_PLANS

EVAL_SPLITS = ("val", "test")


class EpochMeans:
    """Sample-weighted epoch means of the training loss keys, kept as one stacked tensor (a
    single op per step instead of Lightning's per-key accumulation)."""

    def __init__(self):
        self.keys: list[str] | None = None
        self.sums: Tensor | None = None
        self.count = 0

    def update(self, logs: Mapping[str, Tensor], batch_size: int) -> None:
        if self.keys is None:
            self.keys = list(logs)
        elif list(logs) != self.keys:
            raise ValueError(f"training loss keys changed within an epoch: {self.keys} -> {list(logs)}")
        values = torch.stack([logs[k] for k in self.keys]) * batch_size
        self.sums = values if self.sums is None else self.sums + values
        self.count += batch_size

    def compute_and_reset(self) -> dict[str, Tensor]:
        """``{key: mean}`` over the samples since the last reset ({} when none)."""
        out = {} if self.sums is None else dict(zip(self.keys, self.sums / self.count, strict=True))
        self.keys, self.sums, self.count = None, None, 0
        return out


class NTTLitModule(pl.LightningModule):
    """Trains / evaluates ``model`` (``NTTModel``: ``forward(batch, run_planner) -> dict``).

    Args:
        model: the network.
        objective: the weighted loss groups (:class:`~ntt.lit.objective.Objective`).
        optim: AdamW + warm-up + cosine settings.
        run_planner: run the planner (False in the perception stage).
        suite: :class:`~ntt.metrics.suite.EvalSuite` kwargs of the validation / test metrics
            (``conf/suite``; None: the EvalSuite defaults).
        nav_points: m the model is configured for; a batch whose ``nav_path`` is not (B, m + 1, 2)
            stops with a ValueError (None: unchecked).
        config: the resolved run config as plain values; saved as the checkpoint's only
            hyperparameter so checkpoints load with ``torch.load(weights_only=True)``.
    """

    def __init__(
        self,
        model: nn.Module,
        objective: Objective,
        optim: OptimConfig,
        run_planner: bool = True,
        suite: Mapping[str, Any] | None = None,
        nav_points: int | None = None,
        config: dict[str, Any] | None = None,
    ):
        super().__init__()
        if not run_planner and any(objective.active(g) for g in ("target", "plan") if g in objective.weights):
            raise ValueError("stage.run_planner is false but the target / plan losses have weight > 0")
        self.model, self.objective, self.optim_cfg, self.run_planner = model, objective, optim, run_planner
        self.nav_points = nav_points
        self.save_hyperparameters({"config": config or {}})
        self.suites = nn.ModuleDict({s: EvalSuite(**(suite or {})) for s in EVAL_SPLITS})
        self.reference_suites = nn.ModuleDict(
            {
                s: nn.ModuleDict({r: self.suites[s].planning_only() for r in REFERENCE_PLANS})
                for s in EVAL_SPLITS
            }
        )
        self.train_means = EpochMeans()

    @classmethod
    def from_config(cls, cfg: DictConfig | Mapping[str, Any]) -> NTTLitModule:
        """Build from a run config (``conf/train.yaml`` composed, or a checkpoint's saved config)."""
        cfg = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
        model = hydra.utils.instantiate(cfg.model, _convert_="all")
        groups = hydra.utils.instantiate(cfg.loss, _convert_="all")
        objective = Objective(groups, OmegaConf.to_container(cfg.stage.weights, resolve=True))
        optim = OptimConfig(**OmegaConf.to_container(cfg.optim, resolve=True))
        suite = OmegaConf.to_container(cfg.suite, resolve=True) if cfg.get("suite") is not None else None
        run_planner = bool(cfg.stage.run_planner)
        return cls(model, objective, optim, run_planner, suite, int(cfg.nav_points), config=plain(cfg))

    def check_batch(self, batch: dict[str, Tensor]) -> None:
        """ValueError when ``nav_path`` is not (B, nav_points + 1, 2)."""
        m = self.nav_points
        if m is not None and tuple(batch["nav_path"].shape[1:]) != (m + 1, 2):
            raise ValueError(
                f"nav_path has shape {tuple(batch['nav_path'].shape)} but the model is configured for "
                f"nav_points={m}, i.e. (B, {m + 1}, 2)"
            )

    def forward(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        self.check_batch(batch)
        return self.model(batch, run_planner=self.run_planner)

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        """One optimizer step's loss. Every loss key goes to the loggers as ``train/<key>_step``
        on the steps the trainer writes logs (``log_every_n_steps``; Lightning drops step values
        logged in between) and as the epoch mean ``train/<key>`` (sample-weighted) at the end of
        the epoch; the progress bar shows this step's total as ``loss``."""
        loss, logs = self.objective(self(batch), batch)
        bs = batch["ego_future"].shape[0]
        self.log("loss", logs["loss"], prog_bar=True, batch_size=bs, logger=False)
        self.train_means.update(logs, bs)
        every = self.trainer.log_every_n_steps
        if every and (self.global_step + 1) % every == 0:
            step_logs = {f"train/{k}_step": v for k, v in logs.items()}
            self.log_dict(step_logs, batch_size=bs, on_step=True, on_epoch=False)
        return loss

    def on_train_epoch_end(self) -> None:
        means = self.train_means.compute_and_reset()
        self.log_dict({f"train/{k}": v for k, v in means.items()}, sync_dist=True)

    def _eval_step(self, split: str, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Objective, the suites' metrics, and the outputs for callbacks, all in float32 (under mixed
        precision some outputs come out in bf16 / fp16; metrics and pictures work in float32)."""
        outputs = {k: v.float() if v.is_floating_point() else v for k, v in self(batch).items()}
        _, logs = self.objective(outputs, batch)
        bs = batch["ego_future"].shape[0]
        self.log_dict({f"{split}/{k}": v for k, v in logs.items()}, batch_size=bs, sync_dist=True)
        if self.run_planner or self.suites[split].perception:
            self.suites[split].update(outputs, batch)  # without the planner: perception metrics only
        if self.run_planner:
            for name, plan in REFERENCE_PLANS.items():
                self.reference_suites[split][name].update({"plan": plan(batch)}, batch)
        return {k: v.detach() for k, v in outputs.items()}

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> dict[str, Tensor]:
        return self._eval_step("val", batch)

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> dict[str, Tensor]:
        return self._eval_step("test", batch)

    def _log_metrics(self, split: str) -> None:
        suites: dict[str, EvalSuite] = {}
        if self.run_planner or self.suites[split].perception:
            suites[""] = self.suites[split]
        if self.run_planner:
            suites.update({f"{r}/": s for r, s in self.reference_suites[split].items()})
        # compute() already reduces the metric states over processes: every rank logs the same
        # value, and sync_dist (a mean of equal values) only keeps Lightning's check quiet
        for prefix, suite in suites.items():
            values = suite.compute()
            suite.reset()
            self.log_dict({f"{split}/{prefix}{k}": v for k, v in values.items()}, sync_dist=True)

    def on_validation_epoch_end(self) -> None:
        self._log_metrics("val")

    def on_test_epoch_end(self) -> None:
        self._log_metrics("test")

    def configure_optimizers(self) -> dict[str, Any]:
        trainer = self.trainer
        total = int(trainer.estimated_stepping_batches)
        clip = trainer.gradient_clip_val
        opt, sched = build_optimizer(self, self.optim_cfg, total, trainer.precision, clip)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step", "name": "lr"}}
