"""What a run leaves behind besides checkpoints: BEV pictures of validation samples, the wandb
run id of the run directory (so a resumed run continues the same wandb run) and the results
table of a sweep (one row per job, CSV + Markdown)."""

from __future__ import annotations

import csv
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import matplotlib
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.pytorch.loggers import TensorBoardLogger, WandbLogger
from torch import Tensor

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ntt.viz.draw import figure_to_array  # noqa: E402, F401  (re-exported)
from ntt.viz.figures import plan_figure  # noqa: E402


def draw_bev(batch: Mapping[str, Tensor], outputs: Mapping[str, Tensor], i: int, score: float = 0.5):
    """Matplotlib figure of sample ``i`` (the evaluation picture :func:`ntt.viz.figures.plan_figure`:
    GT and decoded map, GT and decoded agents with their modes, navigation path, GT future, target
    candidates and target point, the plan coloured along time; decoded elements above ``score``)."""
    return plan_figure(batch, outputs, i, title="val", score=score)


class BEVPictures(pl.Callback):
    """BEV pictures of the first ``num_samples`` samples of the first validation batch, every
    ``every_n_epochs`` epochs: to wandb / tensorboard when those loggers are active, otherwise
    to ``out_dir/epoch<E>_sample<i>.png``."""

    def __init__(self, out_dir: str, num_samples: int = 4, every_n_epochs: int = 1, score: float = 0.5):
        if num_samples < 0 or every_n_epochs < 1:
            raise ValueError("BEVPictures: need num_samples >= 0 and every_n_epochs >= 1")
        self.out_dir, self.num_samples, self.every_n_epochs, self.score = (
            Path(out_dir),
            num_samples,
            every_n_epochs,
            score,
        )

    def on_validation_batch_end(
        self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0
    ) -> None:
        if (
            batch_idx != 0
            or dataloader_idx != 0
            or trainer.sanity_checking
            or not trainer.is_global_zero
            or trainer.current_epoch % self.every_n_epochs
            or not isinstance(outputs, Mapping)
        ):
            return
        n = min(self.num_samples, batch["ego_future"].shape[0])
        images = [figure_to_array(draw_bev(batch, outputs, i, self.score)) for i in range(n)]
        sent = False
        for logger in trainer.loggers:
            if isinstance(logger, WandbLogger):
                logger.log_image("val/bev", images=images, step=trainer.global_step)
                sent = True
            elif isinstance(logger, TensorBoardLogger):
                for i, img in enumerate(images):
                    logger.experiment.add_image(f"val/bev_{i}", img, trainer.global_step, dataformats="HWC")
                sent = True
        if not sent:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            for i, img in enumerate(images):
                plt.imsave(self.out_dir / f"epoch{trainer.current_epoch:03d}_sample{i}.png", img)


def wandb_run_id(run_dir: str | Path) -> str:
    """The wandb run id of ``run_dir`` (``wandb_id.txt``), created on first use, so that a run
    resumed in the same directory logs into the same wandb run."""
    path = Path(run_dir) / "wandb_id.txt"
    if path.is_file():
        return path.read_text().strip()
    path.parent.mkdir(parents=True, exist_ok=True)
    run_id = uuid.uuid4().hex[:12]
    path.write_text(run_id + "\n")
    return run_id


def _fmt(v: Any) -> str:
    return f"{v:.4f}" if isinstance(v, float) else str(v)


def is_table_metric(key: str) -> bool:
    """Metrics of the results table: ``val/`` and ``test/`` L2, collision, the sample counts ``n``
    they average over (keys ``<split>[/<reference>]/<subset>/<metric>``, as ``ntt-eval``) and the
    total loss (the loss sub-terms and the other suite metrics stay in the loggers)."""
    split, _, name = key.partition("/")
    last = name.split("/")[-1]
    return split in ("val", "test") and (name == "loss" or last == "n" or last.startswith(("l2_", "col_")))


def results_dir(run_dir: Path) -> Path:
    """The sweep directory in a multirun (one table for every job), else the run directory."""
    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        return Path(HydraConfig.get().sweep.dir)
    return run_dir


def append_results(table_dir: str | Path, row: Mapping[str, Any], stem: str = "results") -> Path:
    """Append ``row`` to ``table_dir/<stem>.csv`` (columns = union over rows) and rewrite
    ``<stem>.md`` from it; returns the CSV path. One writer at a time (the basic launcher runs
    jobs in sequence)."""
    table_dir = Path(table_dir)
    table_dir.mkdir(parents=True, exist_ok=True)
    path = table_dir / f"{stem}.csv"
    rows = list(csv.DictReader(path.open())) if path.is_file() else []
    rows.append({k: _fmt(v) for k, v in row.items()})
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, restval="")
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(r.get(c, "") for c in cols) + " |" for r in rows]
    (table_dir / f"{stem}.md").write_text("\n".join(lines) + "\n")
    return path
