"""Training throughput inside Lightning, per stage: what `ntt-train` achieves, loop included.

    .venv/bin/python scripts/benchmark_training.py                       # quickstart stages, batch 16 and 32
    .venv/bin/python scripts/benchmark_training.py --batch 32 --steps 80 --rounds 3
    .venv/bin/python scripts/benchmark_training.py --stages e2e model.planner.candidates.spacing=4.0

Each run is `ntt-train experiment=<stage experiment>` (the real entry point, in process) limited to
``--steps`` training batches of one epoch, validation off (one checkpoint at the end, after
timing), the CSV logger in a temporary folder. The rate is the run's ``train/samples_per_s``
(``TrainingThroughput``: median
over the steps after the first 5 of batch size / step wall time, i.e. loading, forward, losses,
backward, AdamW, logging and the progress bar). Stage 2 starts from ``--init-from`` (default: the
quickstart's stage-1 ``last.ckpt``), so that the map head decodes centerlines and the planner
sees a trained model's number of target candidates (an untrained one decodes almost none and
looks several times cheaper). The data set is the experiment's (the quickstart's by default:
run `bash scripts/quickstart.sh` or `ntt-data data.name=quickstart ...` first). Rounds run the
configurations in turn, so that a load change on the machine hits all of them; the table gives
each configuration's median and its spread over the rounds.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from ntt.cli.train import train
from ntt.lit.config import conf_dir

ROOT = Path(__file__).resolve().parents[1]
STAGES = {"perception": "quickstart_perception", "e2e": "quickstart"}


def run_once(
    experiment: str, batch: int, steps: int, init_from: Path | None, log_dir: Path, extra: list[str]
) -> float:
    overrides = [
        f"experiment={experiment}",
        f"data.batch_size={batch}",
        "trainer.max_epochs=1",
        f"+trainer.limit_train_batches={steps}",
        "+trainer.limit_val_batches=0",
        "callbacks.model_checkpoint.monitor=null",  # no validation to monitor; saved once, after timing
        "callbacks.bev_pictures=null",
        f"paths.log_dir={log_dir}",
        f"name=bench_{experiment}_b{batch}",
        f"init_from={init_from if init_from else 'null'}",
        *extra,
    ]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name="train", overrides=overrides)
    cfg.paths.output_dir = str(log_dir / "train" / cfg.run_name)  # what Hydra's run dir would be
    return train(cfg)["train/samples_per_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stages", default="perception,e2e", help="comma list of perception, e2e")
    ap.add_argument("--batch", type=int, nargs="+", default=[16, 32], help="batch sizes")
    ap.add_argument("--steps", type=int, default=60, help="training batches per run (5 are warm-up)")
    ap.add_argument("--rounds", type=int, default=2, help="runs of every configuration, in turn")
    ap.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    ap.add_argument(
        "--init-from",
        type=Path,
        default=ROOT / "logs/train/quickstart_perception_seed0/checkpoints/last.ckpt",
        help="stage-1 checkpoint stage 2 starts from",
    )
    ap.add_argument("overrides", nargs="*", help="more ntt-train overrides for every run (key=value)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    stages = args.stages.split(",")
    if "e2e" in stages and not args.init_from.is_file():
        raise SystemExit(
            f"no stage-1 checkpoint at {args.init_from}: run scripts/quickstart.sh or pass --init-from"
        )
    configs = [(s, b) for s in stages for b in args.batch]
    rates: dict[tuple[str, int], list[float]] = {c: [] for c in configs}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for stage, batch in configs:
                init = args.init_from if stage == "e2e" else None
                log_dir = Path(tmp) / f"round{r}"
                rate = run_once(STAGES[stage], batch, args.steps, init, log_dir, args.overrides)
                rates[(stage, batch)].append(rate)
    extra = f", overrides: {' '.join(args.overrides)}" if args.overrides else ""
    print(f"\n{args.steps} steps per run, {args.rounds} rounds, {args.threads} threads{extra}\n")
    print("| stage | experiment | batch | samples/s (median) | rounds |")
    print("|---|---|---|---|---|")
    for stage, batch in configs:
        r = rates[(stage, batch)]
        runs = " / ".join(f"{x:.1f}" for x in r)
        print(f"| {stage} | {STAGES[stage]} | {batch} | {statistics.median(r):.1f} | {runs} |")


if __name__ == "__main__":
    main()
