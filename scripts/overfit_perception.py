"""Overfit the perception stage on a few samples: the sanity check of the map / agent decoders.

Builds a tiny procedural data set with the real pipeline (``NTTDataModule.prepare_data``), takes
the first ``--samples`` training samples as ONE fixed batch (no shuffling, no augmentation), trains
the model of ``conf/`` (Hydra compose of ``conf/train.yaml`` with ``stage=perception`` and any
``--override``) on exactly that batch for ``--steps`` AdamW steps (the project's objective and
optimiser), and every ``--every`` steps evaluates map AP and detection AP (the project's
:class:`~ntt.metrics.map_ap.MapAP` / :class:`~ntt.metrics.detection_ap.DetectionAP`, EvalSuite's
default settings) on the SAME samples in eval mode. Prints the learning curve as a table; ``--oracle``
first scores the GT itself as the predictions (must give AP 1.0).

A DETR-style decoder that cannot drive these APs close to 1 here has a fault in the model, the
matching, the losses or the metric, not in the training budget.

    OMP_NUM_THREADS=1 python scripts/overfit_perception.py --samples 16 --steps 2000 --every 250
    python scripts/overfit_perception.py --override model.dim=32 --override optim.lr=3e-4
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import hydra
import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf
from torch import Tensor, nn

from ntt.data.dataset import collate_samples
from ntt.lit.config import conf_dir
from ntt.lit.objective import Objective
from ntt.lit.optim import OptimConfig, build_optimizer
from ntt.metrics.detection_ap import DetectionAP
from ntt.metrics.map_ap import MapAP

# a small, fast procedural data set (the tests' tiny one, tests/tiny_run.py): 8 s scenarios
DATA_OVERRIDES = (
    "data.num_val=1",
    "data.num_test=1",
    "data.traffic.duration_s=8",
    "data.num_workers=0",
    "data.workers=1",
)


def compose_config(data_dir: Path, num_train: int, overrides: Sequence[str] = ()) -> DictConfig:
    """The perception-stage train config (``conf/train.yaml``) with the tiny data set in ``data_dir``."""
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose(
            config_name="train",
            overrides=[
                "stage=perception",
                f"paths.data_dir={data_dir}",
                f"data.num_train={num_train}",
                *DATA_OVERRIDES,
                *overrides,
            ],
        )


def fixed_batch(cfg: DictConfig, num_samples: int, splits: Sequence[str] = ("train",)) -> dict[str, Tensor]:
    """``num_samples`` samples of ``cfg.data`` (built if missing) as one batch, evenly spaced over
    the samples of ``splits`` taken in order (consecutive key frames of one scenario nearly share
    their map: spacing them out makes the samples differ)."""
    dm = hydra.utils.instantiate(cfg.data, _convert_="all")
    dm.prepare_data()
    dm.setup()
    pool = [(split, i) for split in splits for i in range(len(dm.datasets[split]))]
    if len(pool) < num_samples:
        raise ValueError(f"splits {list(splits)} hold {len(pool)} samples, fewer than {num_samples}")
    picks = torch.linspace(0, len(pool) - 1, num_samples).round().long().tolist()
    return collate_samples([dm.datasets[pool[k][0]][pool[k][1]] for k in picks])


def build(cfg: DictConfig) -> tuple[nn.Module, Objective]:
    """The model and the perception objective of ``cfg``."""
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    groups = hydra.utils.instantiate(cfg.loss, _convert_="all")
    return model, Objective(groups, OmegaConf.to_container(cfg.stage.weights, resolve=True))


def perception_ap(outputs: dict[str, Tensor], batch: dict[str, Tensor]) -> dict[str, float]:
    """Map AP and detection AP of ``outputs`` on ``batch`` (MapAP / DetectionAP, EvalSuite defaults)."""
    map_ap, det_ap = MapAP(), DetectionAP()
    map_ap.update(
        outputs["map_points"],
        outputs["map_logits"],
        batch["map_points"],
        batch["map_class"],
        batch["map_mask"],
    )
    det_ap.update(
        outputs["agent_box"],
        outputs["agent_logits"],
        batch["agent_box"],
        batch["agent_class"],
        batch["agent_mask"],
    )
    return {**map_ap.compute(), **det_ap.compute()}


def oracle_ap(batch: dict[str, Tensor], num_classes: int = 4) -> dict[str, float]:
    """Map AP and detection AP of the GT itself as the predictions (class probability ~1), fed one
    sample at a time with only its valid elements / agents (so no padding row is a prediction)."""
    map_ap, det_ap = MapAP(), DetectionAP()
    for i in range(batch["raster"].shape[0]):
        m, a = batch["map_mask"][i], batch["agent_mask"][i]
        map_cls, agent_cls = batch["map_class"][i, m][None], batch["agent_class"][i, a][None]
        map_pts, agent_box = batch["map_points"][i, m][None].float(), batch["agent_box"][i, a][None].float()
        map_ap.update(map_pts, one_hot_logits(map_cls, num_classes), map_pts, map_cls, m[m][None])
        det_ap.update(agent_box, one_hot_logits(agent_cls, num_classes), agent_box, agent_cls, a[a][None])
    return {**map_ap.compute(), **det_ap.compute()}


def one_hot_logits(cls: Tensor, num_classes: int) -> Tensor:
    """Logits (..., C + 1) giving class ``cls`` probability ~1."""
    return torch.nn.functional.one_hot(cls, num_classes + 1).float() * 20.0


def overfit(
    cfg: DictConfig,
    batch: dict[str, Tensor],
    steps: int,
    every: int,
    seed: int = 0,
    freeze_encoder: bool = False,
    log=print,
) -> list[dict[str, float]]:
    """Train on ``batch`` for ``steps`` steps; rows {step, loss, map_map, det_map, ...} every ``every``
    steps (and at step 0) with AP on the same batch in eval mode. ``freeze_encoder``: keep the
    scene encoder at its random initialisation (a control: only the decoders learn)."""
    torch.manual_seed(seed)
    model, objective = build(cfg)
    if freeze_encoder:
        model.encoder.requires_grad_(False)
    optim = OptimConfig(**OmegaConf.to_container(cfg.optim, resolve=True))
    opt, sched = build_optimizer(model, optim, steps)
    clip = cfg.trainer.get("gradient_clip_val")
    rows: list[dict[str, float]] = []
    last: dict[str, Tensor] = {}
    start = time.perf_counter()
    for step in range(steps + 1):
        if step % every == 0 or step == steps:
            model.eval()
            with torch.no_grad():
                ap = perception_ap(model(batch, run_planner=False), batch)
            row = {
                "step": step,
                **{k: float(v) for k, v in last.items()},
                **ap,
                "s": time.perf_counter() - start,
            }
            rows.append(row)
            log(format_row(row))
        if step == steps:
            break
        model.train()
        if freeze_encoder:
            model.encoder.eval()  # no BatchNorm statistics update either
        loss, logs = objective(model(batch, run_planner=False), batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if clip:
            nn.utils.clip_grad_norm_(model.parameters(), float(clip))
        opt.step()
        sched.step()
        last = {
            "loss": logs["loss"],
            **{k.split("/", 1)[1]: v for k, v in logs.items() if k.startswith("loss/")},
        }
    return rows


COLUMNS = ("step", "loss", "map_cls", "map_pts", "agent_cls", "agent_box", "map_map", "det_map", "s")


def format_row(row: dict[str, float]) -> str:
    cells = []
    for c in COLUMNS:
        v = row.get(c, float("nan"))
        cells.append(f"{int(v):>6d}" if c == "step" else f"{v:>9.4f}" if c != "s" else f"{v:>7.0f}")
    return " | ".join(cells)


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=16, help="training = evaluation samples")
    p.add_argument("--scenarios", type=int, default=2, help="training scenarios to build")
    p.add_argument("--splits", nargs="+", default=["train"], help="splits the samples are drawn from")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--every", type=int, default=250, help="evaluate every this many steps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--data-dir", type=Path, default=None, help="data cache (default: a temp dir)")
    p.add_argument("--override", action="append", default=[], help="Hydra override (repeatable)")
    p.add_argument("--oracle", action="store_true", help="also score the GT as the predictions")
    p.add_argument("--freeze-encoder", action="store_true", help="control: the encoder stays random")
    p.add_argument("--blind", action="store_true", help="control: an all-zero raster (input-blind model)")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = args.data_dir or Path(tmp)
        cfg = compose_config(data_dir, args.scenarios, args.override)
        batch = fixed_batch(cfg, args.samples, args.splits)
        if args.blind:
            batch["raster"] = torch.zeros_like(batch["raster"])
        n_map, n_agent = batch["map_mask"].sum(1), batch["agent_mask"].sum(1)
        print(
            f"{args.samples} samples: {int(n_map.sum())} map elements (max {int(n_map.max())}/sample, "
            f"{cfg.model.map_decoder.num_queries} queries), {int(n_agent.sum())} agents "
            f"(max {int(n_agent.max())}/sample, {cfg.model.agent_decoder.num_queries} queries)"
        )
        if args.oracle:
            print("oracle (GT as predictions):", oracle_ap(batch))
        print(" | ".join(f"{c:>9s}" for c in COLUMNS))
        overfit(cfg, batch, args.steps, args.every, args.seed, args.freeze_encoder)


if __name__ == "__main__":
    main()
