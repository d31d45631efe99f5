"""``ntt-viz``: evaluation pictures of a checkpoint on a split (``conf/viz.yaml``).

    ntt-viz ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
    ntt-viz ckpt_path=A.ckpt compare_ckpt=B.ckpt split=val num_samples=4
    ntt-viz ckpt_path=A.ckpt compare_planner=const_vel
    ntt-viz ckpt_path=... data=scenarionet data.dir=/path/to/pkls

The checkpoint (and its saved config) gives the model and the data (:func:`load_module`); a data
group (``data=<conf/data name>``, as in ntt-eval) draws another data set with both models. One
pass over the split scores every sample (:mod:`ntt.viz.selection`: L2 avg up to 3 s, collision);
the few pictured samples are then re-collated and re-run. Written to ``out_dir``
(``logs/viz/<name>_seed<seed>``): ``sample_<idx>.png`` (the first ``num_samples``, turning ones
first), ``side_by_side_<idx>.png`` of those and of the worst-L2 samples when a second model is
given, ``worst_l2.png`` / ``worst_collision.png`` (3 x 3 grids) and ``scores.csv``; with
``wandb=true`` they are also logged to a wandb run (offline unless ``WANDB_MODE`` says otherwise).
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path

import hydra
import lightning.pytorch as pl
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from rich.progress import track

from ntt.cli.errors import ntt_main
from ntt.evaluation.loading import load_module
from ntt.metrics.per_sample import sample_scores
from ntt.viz.figures import plan_figure, side_by_side, worst_grid
from ntt.viz.selection import (
    SampleScores,
    gather_samples,
    run_samples,
    score_loader,
    worst_indices,
)
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

log = logging.getLogger(__name__)
SPLITS = ("val", "test")


def pick_device(name: str) -> torch.device:
    """``auto``: cuda when available, else cpu; otherwise the named torch device."""
    return torch.device(("cuda" if torch.cuda.is_available() else "cpu") if name == "auto" else name)


def model_name(run_cfg: DictConfig, ckpt_path: str, planner: str | None) -> str:
    """``<planner> (<run dir>/<ckpt stem>)``: the (swapped-in) planner class and where it came from."""
    cls = (
        planner or str(OmegaConf.select(run_cfg, "model.planner._target_", default="plan")).rsplit(".", 1)[-1]
    )
    path = Path(ckpt_path)
    run = path.parent.parent.name if path.parent.name == "checkpoints" else path.parent.name
    return f"{cls} ({run}/{path.stem})"


def pictured_samples(scores: SampleScores, num: int, turning_first: bool) -> np.ndarray:
    """Dataset indices of the first ``num`` scored samples, the turning ones first if asked
    (``turning`` is a LEAK from the GT future: used to pick pictures only)."""
    order = np.argsort(~scores.turning, kind="stable") if turning_first else np.arange(len(scores))
    return scores.index[order[:num]]


def write_scores(path: Path, scores: SampleScores) -> None:
    """One CSV row per scored sample (``turning`` / ``command``: LEAK, labels only)."""
    cols = ("index", "l2", "col_rate", "collided", "full", "turning", "command")
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*cols[:5], "turning_LEAK", "command_LEAK"])
        w.writerows(zip(*(getattr(scores, c).tolist() for c in cols), strict=True))


def visualize(cfg: DictConfig) -> list[Path]:
    """Load the model(s), score ``cfg.split``, draw and save the pictures; returns their paths."""
    if cfg.split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {cfg.split!r}")
    if int(cfg.num_samples) < 0 or int(cfg.worst_k) < 0:
        raise ValueError(f"num_samples and worst_k must be >= 0, got {cfg.num_samples}, {cfg.worst_k}")
    pl.seed_everything(int(cfg.seed), workers=True)
    device = pick_device(str(cfg.device))
    overrides = OmegaConf.to_container(cfg.overrides, resolve=True)
    allow = bool(cfg.allow_untrained_planner)
    data = OmegaConf.to_container(cfg.data, resolve=True) if cfg.get("data") is not None else None
    module, run_cfg = load_module(
        cfg.ckpt_path, planner=cfg.planner, overrides=overrides, allow_untrained_planner=allow, data=data
    )
    models = [(model_name(run_cfg, cfg.ckpt_path, cfg.planner), module.to(device))]
    if cfg.compare_ckpt is not None or cfg.compare_planner is not None:
        ckpt_b = cfg.compare_ckpt or cfg.ckpt_path
        module_b, cfg_b = load_module(
            ckpt_b, planner=cfg.compare_planner, overrides=overrides, allow_untrained_planner=allow, data=data
        )
        models.append((model_name(cfg_b, ckpt_b, cfg.compare_planner), module_b.to(device)))
    if cfg.names is not None:
        if len(cfg.names) != len(models):
            raise ValueError(
                f"names: {len(models)} model(s) need {len(models)} name(s), got {list(cfg.names)}"
            )
        models = [(str(n), m) for n, (_, m) in zip(cfg.names, models, strict=True)]

    datamodule = hydra.utils.instantiate(run_cfg.data)  # the first model's data (as ntt-eval)
    datamodule.prepare_data()
    datamodule.setup("test" if cfg.split == "test" else "validate")
    loader = datamodule.test_dataloader() if cfg.split == "test" else datamodule.val_dataloader()
    suite = OmegaConf.select(run_cfg, "suite") or {}  # older checkpoints have none: the vocabulary's box
    size = (float(suite.get("ego_length", EGO_LENGTH)), float(suite.get("ego_width", EGO_WIDTH)))
    total = len(loader) if cfg.max_batches is None else min(len(loader), int(cfg.max_batches))

    def progress(it):
        return track(it, total=total, description=f"scoring {cfg.split}", transient=True)

    scores = score_loader(module, loader, *size, max_batches=cfg.max_batches, progress=progress)
    log.info("%d samples scored, %d with a full 3 s future", len(scores), int(scores.full.sum()))

    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_scores(out / "scores.csv", scores)
    style = {**OmegaConf.to_container(cfg.figure, resolve=True), "ego_size": size}
    dpi = int(cfg.dpi)
    k = int(cfg.worst_k)
    worst_l2 = scores.index[worst_indices(scores.l2, k)]
    collided = np.where(scores.collided, scores.col_rate, np.nan)  # only samples that collide
    worst_col = scores.index[worst_indices(collided, k, tiebreak=scores.l2)]
    picks = pictured_samples(scores, int(cfg.num_samples), bool(cfg.turning_first))
    paths: list[Path] = []

    def save(fig, name: str) -> None:
        fig.savefig(out / name, dpi=dpi)
        paths.append(out / name)

    def gathered(indices: np.ndarray) -> tuple[dict, list[dict]]:
        batch = gather_samples(loader, indices)
        return batch, [run_samples(m, batch) for _, m in models]

    names = [n for n, _ in models]
    if len(picks):
        batch, outs = gathered(picks)
        _check_rerun(scores, picks, batch, outs[0], size)
        for j, idx in enumerate(picks):
            save(
                plan_figure(batch, outs[0], j, f"{cfg.split} #{idx} {names[0]}", **style),
                f"sample_{idx:05d}.png",
            )
    for group, name, title in (
        (worst_l2, "worst_l2", "L2 avg up to 3 s"),
        (worst_col, "worst_collision", "collision"),
    ):
        batch, outs = gathered(group) if len(group) else ({}, [{}])
        grid_title = (
            f"{names[0]} on {cfg.split}: the {len(group)} worst samples by {title} (of {len(scores)})"
        )
        save(worst_grid(batch, outs[0], group.tolist(), grid_title, **style), f"{name}.png")
    if len(models) == 2:
        both = np.concatenate([picks, worst_l2[~np.isin(worst_l2, picks)]])
        if len(both):
            batch, outs = gathered(both)
            for j, idx in enumerate(both):
                fig = side_by_side(batch, outs[0], outs[1], j, names, f"{cfg.split} #{idx}", **style)
                save(fig, f"side_by_side_{idx:05d}.png")
    if cfg.wandb:
        _log_wandb(cfg, paths)
    for p in paths:
        print(p)
    return paths


def _check_rerun(scores: SampleScores, picks: np.ndarray, batch: dict, outputs: dict, size) -> None:
    """Warn when re-running the gathered samples does not reproduce their scores of the pass."""
    again = sample_scores(outputs["plan"], batch, *size)["l2"].numpy()
    before = scores.l2[np.searchsorted(scores.index, picks)]
    if not np.allclose(again, before, atol=1e-3, equal_nan=True):
        log.warning("re-run L2 %s differs from the scoring pass %s (batch-dependent model?)", again, before)


def _log_wandb(cfg: DictConfig, paths: list[Path]) -> None:
    """Log the PNGs to a wandb run (``cfg.wandb_mode``: offline unless configured)."""
    import wandb  # lazy: wandb is slow to import and only needed here

    run = wandb.init(
        project=str(cfg.wandb_project),
        name=str(cfg.run_name),
        dir=str(cfg.out_dir),
        mode=str(cfg.wandb_mode),
        job_type="viz",
        config={"ckpt_path": str(cfg.ckpt_path), "split": str(cfg.split)},
    )
    run.log({f"viz/{p.stem}": wandb.Image(str(p)) for p in paths})
    run.finish()


@ntt_main("viz")
def main(cfg: DictConfig) -> None:
    visualize(cfg)


if __name__ == "__main__":
    main()
