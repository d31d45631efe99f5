"""Time the procedural world generation and measure how busy its scenarios are around the ego.

    .venv/bin/python scripts/profile_procedural.py --seeds 40
    .venv/bin/python scripts/profile_procedural.py --seeds 20 --cprofile 25   # top 25 by tottime
    .venv/bin/python scripts/profile_procedural.py --seeds 20 --traffic num_vehicles=40 num_pedestrians=30

Prints, per style and package, the median (and 10 / 90 % quantiles) of the whole
``generate_scenario`` and the median of its ``build_town`` part (same seed, so the same town),
wall clock and process CPU time; then the traffic around the ego
(:mod:`ntt.scenario.procedural.density`, not timed): agents in the BEV range per sample (mean / p50
/ p95), the share of samples with a lead vehicle in the ego's lane within 30 m, the ego's mean
travel (m) and its share of stopped steps. ``--modules`` times several copies of the package
(e.g. a frozen baseline on PYTHONPATH), interleaved seed by seed, so that a changing machine
load hits them alike; ``--traffic`` overrides TrafficConfig fields of every package.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import importlib
import pstats
import time

import numpy as np

from ntt.scenario.procedural.density import scenario_density


def _timed(fn, seed: int):
    """(result, wall ms, CPU ms) of fn(seed)."""
    w, c = time.perf_counter(), time.process_time()
    out = fn(seed)
    return out, (time.perf_counter() - w) * 1e3, (time.process_time() - c) * 1e3


def _traffic(module, overrides: list[str]):
    """The module's default TrafficConfig with ``key=value`` overrides (typed as the default)."""
    cfg = module.TrafficConfig()
    changes = {}
    for item in overrides:
        key, _, value = item.partition("=")
        if key not in {f.name for f in dataclasses.fields(cfg)}:
            raise ValueError(f"{module.__name__}.TrafficConfig has no field {key!r}")
        changes[key] = type(getattr(cfg, key))(value)
    return dataclasses.replace(cfg, **changes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30, help="seeds 0..N-1 per style")
    ap.add_argument("--styles", nargs="+", default=["default", "heldout"])
    ap.add_argument("--modules", nargs="+", default=["ntt.scenario.procedural"], help="packages to time")
    ap.add_argument("--traffic", nargs="*", default=[], metavar="KEY=VALUE", help="TrafficConfig overrides")
    ap.add_argument("--cprofile", type=int, default=0, metavar="K", help="print the top K functions")
    args = ap.parse_args()
    mods = [importlib.import_module(m) for m in args.modules]
    traffic = [_traffic(m, args.traffic) for m in mods]
    profiler = cProfile.Profile() if args.cprofile else None
    for name in args.styles:
        styles = [getattr(m.TownStyle, name)() for m in mods]
        for m, st, tc in zip(mods, styles, traffic, strict=True):
            m.generate_scenario(0, st, tc)  # warm-up (imports, caches)
        total = {m.__name__: [] for m in mods}
        town = {m.__name__: [] for m in mods}
        density = {m.__name__: [] for m in mods}
        for seed in range(args.seeds):
            for m, st, tc in zip(mods, styles, traffic, strict=True):
                town[m.__name__].append(
                    _timed(lambda s, m=m, st=st: m.build_town(np.random.default_rng(s), st), seed)[1:]
                )
                if profiler:
                    profiler.enable()
                scn, wall, cpu = _timed(lambda s, m=m, st=st, tc=tc: m.generate_scenario(s, st, tc), seed)
                if profiler:
                    profiler.disable()
                total[m.__name__].append((wall, cpu))
                density[m.__name__].append(scenario_density(scn))
        for key in total:
            wall, cpu = np.asarray(total[key]).T
            q = np.percentile(wall, [10, 50, 90])
            print(
                f"{key:22s} {name:8s} n={args.seeds}  scenario median {q[1]:6.1f} ms wall "
                f"(p10 {q[0]:.1f}, p90 {q[2]:.1f}), {np.median(cpu):6.1f} ms CPU (mean {cpu.mean():.1f});  "
                f"town median {np.median(np.asarray(town[key])[:, 0]):5.1f} ms wall"
            )
            ds = density[key]
            counts = np.concatenate([d.in_range for d in ds])
            print(
                f"{'':31s} agents in BEV range per sample mean {counts.mean():5.2f} "
                f"p50 {np.percentile(counts, 50):4.1f} p95 {np.percentile(counts, 95):4.1f}; "
                f"lead vehicle <= 30 m in {np.concatenate([d.lead for d in ds]).mean():5.1%} of samples; "
                f"ego travel mean {np.mean([d.travel for d in ds]):5.1f} m, "
                f"stopped {np.mean([d.stopped for d in ds]):5.1%} of steps"
            )
    if profiler:
        pstats.Stats(profiler).sort_stats("tottime").print_stats(args.cprofile)


if __name__ == "__main__":
    main()
