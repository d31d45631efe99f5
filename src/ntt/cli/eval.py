"""``ntt-eval``: evaluate a checkpoint on the test split with the config saved in it.

    ntt-eval ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
    ntt-eval ckpt_path=... split=val +overrides.data.batch_size=2

The checkpoint's config (its only hyperparameter; the same as ``config.yaml`` beside it) rebuilds
the model and the data; the weights load strictly. The metrics table is printed and saved as
``metrics.md`` / ``metrics.csv`` (L2, collision, loss; the loss sub-terms are printed by
Lightning) in this run's directory (``logs/eval/<name>_seed<seed>``).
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
from ntt.lit.module import NTTLitModule

log = logging.getLogger(__name__)
SPLITS = ("val", "test")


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
    return metrics


@hydra.main(config_path=str(conf_dir()), config_name="eval", version_base="1.3")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
