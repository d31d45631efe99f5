"""``ntt-eval``: evaluate a checkpoint on the test split with the config saved in it.

    ntt-eval ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
    ntt-eval ckpt_path=... split=val +overrides.data.batch_size=2

The checkpoint's config (its only hyperparameter; the same as ``config.yaml`` beside it) rebuilds
the model and the data; the weights load strictly. The metrics table is printed and saved as
``metrics.md`` / ``metrics.csv`` (L2, collision, loss; the loss sub-terms are printed by
Lightning) in this run's directory (``logs/eval/<name>_seed<seed>``). Then the planner and the
constant-velocity reference (``<split>/const_vel/...``, same metric, same samples) are printed
side by side and saved as ``comparison.md``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
import lightning.pytorch as pl
from omegaconf import DictConfig, OmegaConf

from ntt.lit.checkpoint import read_checkpoint
from ntt.lit.config import conf_dir
from ntt.lit.logging import append_results, is_table_metric
from ntt.lit.module import BASELINE, NTTLitModule

log = logging.getLogger(__name__)
SPLITS = ("val", "test")
COMPARED = {  # metric key -> column of the side-by-side table (L2 average up to t, ST-P3 / VAD)
    **{f"l2_{t}": f"L2 {t} (m)" for t in ("1s", "2s", "3s", "avg")},
    **{f"col_{t}": f"col {t} (%)" for t in ("1s", "2s", "3s", "avg")},
}


def comparison_table(metrics: dict[str, float], split: str, planner: str) -> str:
    """Markdown table: one row for ``planner`` (``<split>/<metric>``), one for the constant-velocity
    reference (``<split>/const_vel/<metric>``); a metric absent from ``metrics`` shows as ``-``."""

    def row(name: str, prefix: str) -> str:
        cells = [f"{metrics[k]:.3f}" if (k := prefix + m) in metrics else "-" for m in COMPARED]
        return f"| {name} | " + " | ".join(cells) + " |"

    head = f"| plan ({split}) | " + " | ".join(COMPARED.values()) + " |"
    rows = [row(planner, f"{split}/"), row(BASELINE, f"{split}/{BASELINE}/")]
    return "\n".join([head, "|---" * (len(COMPARED) + 1) + "|", *rows]) + "\n"


def evaluate(cfg: DictConfig) -> dict[str, float]:
    """Load ``cfg.ckpt_path`` and its config, run the ``cfg.split`` loop, save and return the metrics."""
    if cfg.split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {cfg.split!r}")
    ckpt = read_checkpoint(cfg.ckpt_path)
    saved = ckpt.get("hyper_parameters", {}).get("config")
    if not saved:
        raise ValueError(f"{cfg.ckpt_path}: no saved config in the checkpoint (not written by ntt-train?)")
    run_cfg = OmegaConf.merge(OmegaConf.create(saved), cfg.overrides)
    pl.seed_everything(int(cfg.seed), workers=True)
    module = NTTLitModule.from_config(run_cfg)
    module.load_state_dict(ckpt["state_dict"], strict=True)
    datamodule = hydra.utils.instantiate(run_cfg.data)
    trainer = pl.Trainer(
        **OmegaConf.to_container(cfg.trainer, resolve=True), default_root_dir=cfg.paths.output_dir
    )
    run = trainer.test if cfg.split == "test" else trainer.validate
    results = run(module, datamodule=datamodule)[0]
    metrics = {k: float(v) for k, v in sorted(results.items())}
    out_dir = Path(cfg.paths.output_dir)
    table = {k: round(v, 6) for k, v in metrics.items() if is_table_metric(k)}
    row = {"ckpt": str(cfg.ckpt_path), "split": cfg.split, **table}
    append_results(out_dir, row, stem="metrics")  # one row per evaluation run into this directory
    print((out_dir / "metrics.md").read_text())
    planner = str(OmegaConf.select(run_cfg, "model.planner._target_", default="plan")).rsplit(".", 1)[-1]
    comparison = comparison_table(metrics, cfg.split, planner)
    (out_dir / "comparison.md").write_text(comparison)
    print(comparison)
    return metrics


@hydra.main(config_path=str(conf_dir()), config_name="eval", version_base="1.3")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
