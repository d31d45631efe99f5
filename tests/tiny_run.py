"""Tiny training runs for the tests: the overrides that make a run take seconds on 2 cores and the
train config as ``ntt-train`` composes it. Import as ``from tiny_run import ...`` (tests/ is on
sys.path); the shared data cache is the ``data_root`` fixture of conftest.py."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir

from ntt.lit.config import conf_dir

CONF = str(conf_dir())
TINY_DATA = [
    "data.num_train=2",
    "data.num_val=1",
    "data.num_test=1",
    "data.traffic.duration_s=8",
    "data.num_workers=0",
    "data.workers=1",
    "data.batch_size=2",
]
TINY_MODEL = [
    "model.dim=32",
    "model.encoder.widths=[16,32,32]",
    "model.map_decoder.num_queries=8",
    "model.map_decoder.num_layers=1",
    "model.map_decoder.ffn_dim=64",
    "model.agent_decoder.num_queries=8",
    "model.agent_decoder.num_layers=1",
    "model.agent_decoder.ffn_dim=64",
]
TINY_TRAIN = [
    "trainer.max_epochs=1",
    "+trainer.limit_train_batches=2",
    "+trainer.limit_val_batches=1",
    "+trainer.limit_test_batches=1",
    "trainer.log_every_n_steps=1",
    "optim.warmup_steps=1",
    "callbacks.bev_pictures.num_samples=1",
]


def tiny(data_root: Path, log_dir: Path, *overrides: str) -> list[str]:
    return [
        f"paths.data_dir={data_root}",
        f"paths.log_dir={log_dir}",
        *TINY_DATA,
        *TINY_MODEL,
        *TINY_TRAIN,
        *overrides,
    ]


def compose_train(data_root: Path, log_dir: Path, *overrides: str):
    """The train config as ``ntt-train`` would see it, its run dir under ``log_dir``."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="train", overrides=tiny(data_root, log_dir, *overrides))
    run_dir = log_dir / "train" / cfg.run_name
    cfg.paths.output_dir = str(run_dir)
    return cfg
