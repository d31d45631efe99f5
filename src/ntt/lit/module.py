"""The LightningModule of both training stages (perception, end to end).

One module, two stages: the stage config sets the loss-group weights and whether the planner runs
(``run_planner``; False in the perception stage, so the planner's parameters get no gradient).
Validation / test compute the objective (``val/loss``) and, when the planner runs, the planning
metrics L2 and collision @ 1 / 2 / 3 s on all samples and on the turning subset
(``turn/...``; **the turning flag is derived from the GT future: a LEAK used only to select the
Table 3 subset**, never as a model input). The same metrics, on the same samples, are reported
for the constant-velocity reference plan under ``<split>/const_vel/...`` (it reads only the ego's
past: :func:`ntt.planning.constant_velocity_plan`).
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
from ntt.metrics.planning import PlanCollision, PlanL2
from ntt.planning import constant_velocity_plan

BASELINE = "const_vel"  # metric prefix of the constant-velocity reference plan


class PlanMetrics(nn.Module):
    """PlanL2 + PlanCollision over all samples and over the turning subset (LEAK-selected)."""

    def __init__(self, ego_length: float = 4.084, ego_width: float = 1.85):
        super().__init__()
        self.l2, self.l2_turn = PlanL2(), PlanL2()
        self.col = PlanCollision(ego_length, ego_width)
        self.col_turn = PlanCollision(ego_length, ego_width)

    def update(self, plan: Tensor, batch: Mapping[str, Tensor]) -> None:
        gt, mask = batch["ego_future"], batch["ego_future_mask"]
        agents = (batch["agent_box"], batch["agent_future"], batch["agent_future_mask"], batch["agent_mask"])
        turning = batch["turning"].bool()  # LEAK (from GT future): subset selection only
        for l2, col, where in ((self.l2, self.col, None), (self.l2_turn, self.col_turn, turning)):
            l2.update(plan, gt, mask, where=where)
            col.update(plan, gt, mask, *agents, where=where, agent_class=batch["agent_class"])

    def compute_and_reset(self) -> dict[str, Tensor]:
        """L2 and collision keys, plus ``samples``: the number of samples (all processes) the L2
        is averaged over (those with a full GT future); the same under ``turn/``."""
        out = {**self.l2.compute(), **self.col.compute()}
        out.update({f"turn/{k}": v for k, v in {**self.l2_turn.compute(), **self.col_turn.compute()}.items()})
        for m in (self.l2, self.l2_turn, self.col, self.col_turn):
            m.reset()
        return out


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
        metric: ``PlanMetrics`` kwargs (ego box size).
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
        metric: Mapping[str, float] | None = None,
        nav_points: int | None = None,
        config: dict[str, Any] | None = None,
    ):
        super().__init__()
        if not run_planner and any(objective.active(g) for g in ("target", "plan") if g in objective.weights):
            raise ValueError("stage.run_planner is false but the target / plan losses have weight > 0")
        self.model, self.objective, self.optim_cfg, self.run_planner = model, objective, optim, run_planner
        self.nav_points = nav_points
        self.save_hyperparameters({"config": config or {}})
        self.metrics = nn.ModuleDict({s: PlanMetrics(**(metric or {})) for s in ("val", "test")})
        self.baseline_metrics = nn.ModuleDict({s: PlanMetrics(**(metric or {})) for s in ("val", "test")})
        self.train_means = EpochMeans()

    @classmethod
    def from_config(cls, cfg: DictConfig | Mapping[str, Any]) -> NTTLitModule:
        """Build from a run config (``conf/train.yaml`` composed, or a checkpoint's saved config)."""
        cfg = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
        model = hydra.utils.instantiate(cfg.model, _convert_="all")
        groups = hydra.utils.instantiate(cfg.loss, _convert_="all")
        objective = Objective(groups, OmegaConf.to_container(cfg.stage.weights, resolve=True))
        optim = OptimConfig(**OmegaConf.to_container(cfg.optim, resolve=True))
        metric = OmegaConf.to_container(cfg.metric, resolve=True)
        run_planner = bool(cfg.stage.run_planner)
        return cls(model, objective, optim, run_planner, metric, int(cfg.nav_points), config=plain(cfg))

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
        """Objective, planning metrics, and the outputs for callbacks, all in float32 (under mixed
        precision some outputs come out in bf16 / fp16; metrics and pictures work in float32)."""
        outputs = {k: v.float() if v.is_floating_point() else v for k, v in self(batch).items()}
        _, logs = self.objective(outputs, batch)
        bs = batch["ego_future"].shape[0]
        self.log_dict({f"{split}/{k}": v for k, v in logs.items()}, batch_size=bs, sync_dist=True)
        if self.run_planner:
            self.metrics[split].update(outputs["plan"], batch)
            self.baseline_metrics[split].update(constant_velocity_plan(batch["ego_history"]), batch)
        return {k: v.detach() for k, v in outputs.items()}

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> dict[str, Tensor]:
        return self._eval_step("val", batch)

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> dict[str, Tensor]:
        return self._eval_step("test", batch)

    def _log_metrics(self, split: str) -> None:
        if self.run_planner:
            # compute() already reduces the metric states over processes: every rank logs the same
            # value, and sync_dist (a mean of equal values) only keeps Lightning's check quiet
            values = self.metrics[split].compute_and_reset()
            self.log_dict({f"{split}/{k}": v for k, v in values.items()}, sync_dist=True)
            values = self.baseline_metrics[split].compute_and_reset()
            self.log_dict({f"{split}/{BASELINE}/{k}": v for k, v in values.items()}, sync_dist=True)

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
