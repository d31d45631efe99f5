"""``ntt-eval``: evaluate a checkpoint with the full evaluation suite, on the config saved in it.

    ntt-eval ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
    ntt-eval ckpt_path=... split=val planner=const_vel perturbation.lateral_m=2
    ntt-eval ckpt_path=... perturbation.exit_swap=true     # decision samples: another exit's path
    ntt-eval ckpt_path=... data=scenarionet data.dir=/path/to/pkls batch_size=8

The checkpoint's config (its only hyperparameter, checked to name only ``ntt`` classes) rebuilds
the model and the data; the weights load strictly (``planner=`` swaps in another planner, and a
planner the checkpoint did not train is refused: see :mod:`ntt.evaluation.loading`). Choosing a
data group (``data=<conf/data name>``, then its keys as ``data.<key>=``) evaluates on that data
set instead of the checkpoint's; ``batch_size`` / ``num_workers`` override either. The loop
is :func:`ntt.evaluation.runner.evaluate`: every metric of :class:`~ntt.metrics.suite.EvalSuite`
on every subset, for the model and for the constant-velocity reference on the same samples.
Written to this run's directory (``logs/eval/<name>_seed<seed>``): ``metrics.json`` (every value),
``metrics.md`` (main metrics per subset), ``comparison.md`` (model vs const_vel) and one row of
``results.csv`` / ``results.md`` per evaluation (all-samples metrics).
"""

from __future__ import annotations

import itertools
import json
import logging
from pathlib import Path

import hydra
import lightning.pytorch as pl
from omegaconf import DictConfig, OmegaConf

from ntt.cli.errors import ntt_main
from ntt.data.splits import SPLITS  # train too: to tell underfitting from poor generalisation
from ntt.evaluation.loading import load_module
from ntt.evaluation.runner import MODEL
from ntt.evaluation.runner import evaluate as run_suite
from ntt.evaluation.tables import Column, horizon_columns, markdown_table
from ntt.lit.logging import append_results
from ntt.metrics.suite import EvalSuite
from ntt.planning.nav_perturb import NavPerturbation

log = logging.getLogger(__name__)
MAIN = [*horizon_columns("l2_stp3", "L2", "m"), *horizon_columns("col_box", "col box", "%")]
MAIN += [
    Column("col_vad_avg", "col vad avg (%)"),
    Column("l2_uniad_avg", "L2@t avg (m)"),
    Column("exit_match", "exit match (%)", digits=1),
    Column("exit_match_decided", "exit match, GT decided (%)", digits=1),
    Column("exit_swap_follow", "exit swap follow (%)", digits=1),
    Column("n", "samples", digits=0),
]


def planner_name(cfg: DictConfig, swapped: str | None) -> str:
    return swapped or str(OmegaConf.select(cfg, "model.planner._target_", default="plan")).rsplit(".", 1)[-1]


def loader_overrides(cfg: DictConfig) -> dict:
    """``cfg.overrides`` with the ``batch_size`` / ``num_workers`` keys that are set merged into its
    ``data`` section."""
    loader = {k: cfg[k] for k in ("batch_size", "num_workers") if cfg.get(k) is not None}
    base = OmegaConf.create(OmegaConf.to_container(cfg.overrides, resolve=True))
    return OmegaConf.to_container(OmegaConf.merge(base, {"data": loader} if loader else {}))


def evaluate(cfg: DictConfig) -> dict[str, float]:
    """Load ``cfg.ckpt_path``, run the suite on ``cfg.split``; save and return the metrics
    ``<split>/<subset>/<metric>`` (the const_vel reference: ``<split>/const_vel/<subset>/<metric>``)."""
    if cfg.split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {cfg.split!r}")
    pl.seed_everything(int(cfg.seed), workers=True)
    module, run_cfg = load_module(
        cfg.ckpt_path,
        planner=cfg.planner,
        overrides=loader_overrides(cfg),
        data=OmegaConf.to_container(cfg.data, resolve=True) if cfg.get("data") is not None else None,
        allow_untrained_planner=bool(cfg.allow_untrained_planner),
    )
    datamodule = hydra.utils.instantiate(run_cfg.data)
    datamodule.prepare_data()
    loader = datamodule.eval_dataloader(cfg.split)
    if cfg.limit_batches is not None:
        loader = list(itertools.islice(loader, int(cfg.limit_batches)))
    perturbation = NavPerturbation(**OmegaConf.to_container(cfg.perturbation))
    suite = EvalSuite(**OmegaConf.to_container(cfg.suite))
    result = run_suite(module, loader, suite, perturbation, device=cfg.device, progress=bool(cfg.progress))
    log.info("%d samples in %.1f s (%.0f samples/s)", result.samples, result.seconds, result.samples_per_s)

    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = planner_name(run_cfg, cfg.planner)
    (out_dir / "metrics.json").write_text(json.dumps(result.metrics, indent=1))
    subsets = sorted({k.split("/", 1)[0] for k in result.metrics[MODEL]}, key=lambda s: (s != "all", s))
    per_subset = {
        s: [
            {
                f"all/{k.split('/', 1)[1]}": v
                for k, v in result.metrics[MODEL].items()
                if k.startswith(s + "/")
            }
        ]
        for s in subsets
    }
    head = f"# {name} on {cfg.split} ({result.samples} samples; perturbation {perturbation.name})\n\n"
    (out_dir / "metrics.md").write_text(head + markdown_table(per_subset, MAIN, first="subset"))
    compared = {name: [result.metrics[MODEL]], "const_vel": [result.metrics["const_vel"]]}
    comparison = "".join(
        f"\n{subset}:\n\n" + markdown_table(compared, MAIN, subset=subset, digits=3)
        for subset in ("all", "turning", "decision")
    )
    (out_dir / "comparison.md").write_text(comparison)
    flat = {f"{cfg.split}/{k}": v for k, v in result.metrics[MODEL].items()}
    flat.update({f"{cfg.split}/const_vel/{k}": v for k, v in result.metrics["const_vel"].items()})
    row = {"ckpt": str(cfg.ckpt_path), "planner": name, "split": cfg.split, "perturbation": perturbation.name}
    row.update({k: round(v, 6) for k, v in flat.items() if k.split("/", 1)[1].startswith("all/")})
    append_results(out_dir, row, stem="results")  # one row per evaluation run into this directory
    print((out_dir / "metrics.md").read_text())
    print(comparison)
    return flat


@ntt_main("eval")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
