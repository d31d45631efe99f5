"""Where a closed-loop run's time goes: routes, observations, planner, reference, tracker, traffic,
scoring (``ntt-sim``'s pieces, timed in one run).

    .venv/bin/python scripts/benchmark_sim.py --planner expert --routes 50
    .venv/bin/python scripts/benchmark_sim.py --ckpt logs/train/quickstart_seed0/checkpoints/last.ckpt
    .venv/bin/python scripts/benchmark_sim.py --planner const_vel --traffic log --threads 1

Each piece is timed by wrapping its function (the wrappers add microseconds per call); prints one
Markdown row per piece with its total seconds, its share of the simulation and its calls, then the
simulated seconds per wall second of the simulation alone and of the whole run.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import torch
from omegaconf import OmegaConf

import ntt.sim.simulator as simulator
from ntt.data.splits import sample_config
from ntt.evaluation.loading import compose_train, load_module, planner_config
from ntt.sim.config import SimConfig
from ntt.sim.drivers import ExpertDriver, ModelDriver, RulePlanner
from ntt.sim.metrics import score_drive
from ntt.sim.observation import RouteObserver
from ntt.sim.routes import make_routes
from ntt.sim.tracker import TRACKERS
from ntt.sim.traffic import TRAFFIC

TOTALS: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)


def timed(name: str, fn):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TOTALS[name] += time.perf_counter() - start
            CALLS[name] += 1

    return wrapper


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", help="a checkpoint whose model drives (default: --planner, rule-based)")
    ap.add_argument("--planner", default="expert", help="expert | const_vel | nav_follow (no --ckpt)")
    ap.add_argument("--routes", type=int, default=50)
    ap.add_argument("--route-s", type=float, default=20.0)
    ap.add_argument("--traffic", default="reactive", choices=("reactive", "log"))
    ap.add_argument("--threads", type=int, help="torch threads (default: torch's)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    t_all = time.perf_counter()
    sim = SimConfig(num_routes=args.routes, route_s=args.route_s, traffic=args.traffic)
    if args.ckpt:
        module, run_cfg = load_module(args.ckpt)
        data = OmegaConf.to_container(run_cfg.data, resolve=True)
    else:
        data = OmegaConf.to_container(compose_train(["paths.output_dir=."]).data, resolve=True)
    start = time.perf_counter()
    routes = make_routes(data, sim)
    TOTALS["routes (scenario generation)"] = time.perf_counter() - start
    if args.ckpt:
        driver = ModelDriver(module, "model")
    elif args.planner == "expert":
        driver = ExpertDriver([r.log.ego.xy for r in routes])
    else:
        import hydra

        driver = RulePlanner(hydra.utils.instantiate(planner_config(args.planner)), args.planner)

    RouteObserver.observe = timed("observations (sample builder)", RouteObserver.observe)
    RouteObserver.__init__ = timed("observer set-up (static raster, ...)", RouteObserver.__init__)
    simulator.collate_samples = timed("collate", simulator.collate_samples)
    driver.plan = timed("planner", driver.plan)
    simulator.reference_from_plan = timed("reference", simulator.reference_from_plan)
    for cls in TRACKERS.values():
        cls.step = timed("tracker", cls.step)
    for cls in set(TRAFFIC.values()):
        cls.step = timed("traffic", cls.step)

    start = time.perf_counter()
    out = simulator.simulate(routes, driver, sim, sample_config(data), progress=False)
    sim_s = time.perf_counter() - start
    start = time.perf_counter()
    for d in out.drives:
        score_drive(d)
    TOTALS["scoring"] = time.perf_counter() - start
    CALLS["scoring"] = len(out.drives)
    total = time.perf_counter() - t_all

    print(f"{args.routes} routes x {args.route_s:.0f} s, {args.traffic} traffic, driver {driver.name}, ")
    print(f"torch threads {torch.get_num_threads()}\n")
    print("| piece | s | share of the simulation | calls |")
    print("|---|---|---|---|")
    inside = ("observations", "observer", "collate", "planner", "reference", "tracker", "traffic")
    for name, seconds in TOTALS.items():
        share = f"{100 * seconds / sim_s:.0f} %" if name.startswith(inside) else "-"
        print(f"| {name} | {seconds:.2f} | {share} | {CALLS.get(name, 1)} |")
    print(f"| simulation (all of the above inside simulate) | {sim_s:.2f} | 100 % | 1 |")
    print(f"| whole run (with loading and scoring) | {total:.2f} | - | 1 |")
    rates = f"{out.simulated_s / sim_s:.1f} (simulation), {out.simulated_s / total:.1f} (run)"
    print(f"\nsimulated s per wall s: {rates}")


if __name__ == "__main__":
    main()
