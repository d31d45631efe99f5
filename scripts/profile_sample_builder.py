"""Time the sample builder alone: median ms per sample of ``build_samples`` on procedural scenarios.

    .venv/bin/python scripts/profile_sample_builder.py --scenarios 8 --repeats 5
    .venv/bin/python scripts/profile_sample_builder.py --scenarios 4 --profile 25   # top 25 by tottime
    PYTHONPATH=/tmp/base .venv/bin/python scripts/profile_sample_builder.py --module baseline ntt.sample

Builds ``--scenarios`` procedural scenarios once (seeds 0..N-1, ``TownStyle.default()``,
``TrafficConfig()``), then, per repeat, builds every sample of every scenario and divides the
time by the number of samples; prints the median (and min / max) over repeats per module.
``--module`` names packages providing ``builder.build_samples`` and ``config.SampleConfig``
(e.g. a frozen baseline copy on PYTHONPATH) so that before / after are timed in one process,
interleaved repeat by repeat so that a load change hits both alike.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import pstats
import time

import numpy as np

from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", type=int, default=8, help="procedural seeds 0..N-1")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--module", nargs="+", default=["ntt.sample"], help="packages with builder / config")
    ap.add_argument("--profile", type=int, default=0, metavar="K", help="print the top K functions")
    args = ap.parse_args()
    scenarios = [generate_scenario(s, TownStyle.default(), TrafficConfig()) for s in range(args.scenarios)]
    builders = []
    for name in args.module:
        build = importlib.import_module(f"{name}.builder").build_samples
        cfg = importlib.import_module(f"{name}.config").SampleConfig()
        build(scenarios[0], cfg, 0, 0)  # warm-up (imports, caches)
        builders.append((name, build, cfg))
    times: dict[str, list[float]] = {name: [] for name, _, _ in builders}
    profiler = cProfile.Profile() if args.profile else None
    for _ in range(args.repeats):
        for name, build, cfg in builders:
            if profiler:
                profiler.enable()
            start, count = time.perf_counter(), 0
            for i, scn in enumerate(scenarios):
                count += len(build(scn, cfg, i, 0))
            times[name].append((time.perf_counter() - start) * 1e3 / count)
            if profiler:
                profiler.disable()
    for name, ms in times.items():
        print(
            f"{name:16s} {count} samples x {args.repeats}: median {np.median(ms):.3f} ms/sample "
            f"(min {min(ms):.3f}, max {max(ms):.3f}) = {1e3 / np.median(ms):.0f} samples/s"
        )
    if profiler:
        pstats.Stats(profiler).sort_stats("tottime").print_stats(args.profile)


if __name__ == "__main__":
    main()
