"""Diagnose the target planners: predicted target vs the oracle target, on the test split.

    .venv/bin/python scripts/diagnose_targets.py                      # the default reproduction's runs
    .venv/bin/python scripts/diagnose_targets.py --prefix repro_fast --seeds 0

For each ``logs/train/<prefix>_<planner>_seed<seed>`` best checkpoint of ntt / target_emb /
target_cmd, the test split is evaluated twice (planning metrics, subsets all + turning):
``predicted`` (as deployed) and ``oracle``, where completion is conditioned on the candidate
nearest the GT 3 s end point (the teacher forcing of training: the planner's ``training`` flag
alone is set, every submodule stays in eval mode). It also reports how close the candidate set
comes to the GT end point. The gap between the two rows is what the target classifier costs.
"""

from __future__ import annotations

import argparse
import statistics as st
from pathlib import Path

import hydra
import torch

from ntt.data.dataset import raster_to_float
from ntt.evaluation.loading import load_module
from ntt.evaluation.runner import MODEL, evaluate
from ntt.metrics.suite import EvalSuite
from ntt.model.planner.base import gather_points
from ntt.model.planner.candidates import nearest_candidate
from ntt.paths import REPO_ROOT

MODES = ("predicted", "oracle")


def with_oracle_target(module, oracle: bool):
    """``module`` whose ``.eval()`` (called by :func:`evaluate`) leaves the planner's own
    ``training`` flag at ``oracle``: teacher forcing on, no dropout / norm change."""

    def patched_eval():
        type(module).eval(module)
        module.model.planner.training = oracle
        return module

    module.eval = patched_eval
    return module


@torch.inference_mode()
def candidate_gap(module, loader) -> float:
    """Mean distance (m) from the GT 3 s end point to its nearest target candidate."""
    gaps = []
    for batch in loader:
        batch = raster_to_float(batch)
        out = module(batch)
        gt = batch["ego_future"][:, -1, :2]
        best = gather_points(
            out["target_candidates"], nearest_candidate(out["target_candidates"], out["target_mask"], gt)
        )
        gaps += (best - gt).norm(dim=-1)[batch["ego_future_mask"].all(-1)].tolist()
    return sum(gaps) / len(gaps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--logs", type=Path, default=REPO_ROOT / "logs" / "train", help="training run directories"
    )
    ap.add_argument("--prefix", default="repro", help="run-name prefix (reproduce_paper.py: the budget name)")
    ap.add_argument("--planners", nargs="*", default=["ntt", "target_emb", "target_cmd"])
    ap.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    args = ap.parse_args()
    dm, rows = None, {}
    for planner in args.planners:
        for seed in args.seeds:
            ckpts = sorted(
                (args.logs / f"{args.prefix}_{planner}_seed{seed}" / "checkpoints").glob("best-*.ckpt")
            )
            module, cfg = load_module(ckpts[-1])
            if dm is None:
                dm = hydra.utils.instantiate(cfg.data)
                dm.setup("test")
            res = {}
            for mode in MODES:
                with_oracle_target(module, mode == "oracle")
                suite = EvalSuite(perception=False, subsets=("all", "turning"))
                res[mode] = evaluate(
                    module, dm.test_dataloader(), suite, references=(), progress=False
                ).metrics[MODEL]
            del module.eval
            rows.setdefault(planner, []).append((res, candidate_gap(module.eval(), dm.test_dataloader())))

    def cell(runs, mode: str, key: str) -> str:
        v = [r[0][mode][key] for r in runs]
        return f"{st.mean(v):.3f} ± {st.stdev(v):.3f}" if len(v) > 1 else f"{v[0]:.3f}"

    print("| planner | target | L2 avg all (m) | L2 avg turning (m) | col box avg (%) | target miss (%) |")
    print("|---|---|---|---|---|---|")
    for planner, runs in rows.items():
        for mode in MODES:
            keys = ("all/l2_stp3_avg", "turning/l2_stp3_avg", "all/col_box_avg")
            miss = cell(runs, mode, "all/target_miss") if mode == "predicted" else "–"
            print(f"| {planner} | {mode} | " + " | ".join(cell(runs, mode, k) for k in keys) + f" | {miss} |")
        gap = st.mean(r[1] for r in runs)
        print(f"| {planner} | nearest candidate to the GT end point: {gap:.3f} m | | | | |")


if __name__ == "__main__":
    main()
