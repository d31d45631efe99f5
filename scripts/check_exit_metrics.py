"""The exit metrics of the rule-based plans on a built split, clean and with the exit swap.

    .venv/bin/python scripts/check_exit_metrics.py data/procedural-<hash8>/test

A sanity check of the decision samples (docs/metrics.md): the ground-truth future should end in
the route's exit and never in another, ``nav_follow`` (which drives along the navigation path)
should take the route's exit on the clean path and the swapped-in exit under the swap, and
``const_vel`` (which ignores the path) should not care. Prints, per plan and per setting, the
decision samples counted and ``exit_match`` / ``exit_none`` / ``exit_swap_follow`` (%).
"""

from __future__ import annotations

import argparse

import torch
from torch.utils.data import DataLoader

from ntt.data.dataset import ShardDataset, collate_samples
from ntt.metrics.suite import EvalSuite
from ntt.model.planner.nav_follow import nav_follow_plan
from ntt.planning import constant_velocity_plan
from ntt.planning.nav_perturb import NavPerturbation, perturb_batch

PLANS = {
    "ground truth": lambda b: b["ego_future"][..., :2],
    "const_vel": lambda b: constant_velocity_plan(b["ego_history"]),
    "nav_follow": lambda b: nav_follow_plan(b["nav_path"], b["ego_history"]),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("split_dir", help="a built split folder (with manifest.json)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the exit-swap draws")
    args = ap.parse_args()
    loader = DataLoader(ShardDataset(args.split_dir), batch_size=64, collate_fn=collate_samples)
    print("| plan | path | decision samples | exit_match (%) | exit_none (%) | exit_swap_follow (%) |")
    print("|---|---|---|---|---|---|")
    for swap in (False, True):
        suites = {name: EvalSuite(perception=False, subsets=("decision",)) for name in PLANS}
        with torch.inference_mode():
            for batch in loader:
                batch = perturb_batch(batch, NavPerturbation(exit_swap=swap, seed=args.seed))
                for name, plan in PLANS.items():
                    suites[name].update({"plan": plan(batch)}, batch)
        for name, suite in suites.items():
            m = suite.compute()
            cells = [f"{m[f'decision/{k}']:.1f}" for k in ("exit_match", "exit_none", "exit_swap_follow")]
            print(
                f"| {name} | {'exit swap' if swap else 'clean'} | {m['decision/n']:.0f} | "
                + " | ".join(cells)
                + " |"
            )


if __name__ == "__main__":
    main()
