"""Time the procedural world generation: median ms per scenario over N seeds per town style.

    .venv/bin/python scripts/profile_procedural.py --seeds 40
    .venv/bin/python scripts/profile_procedural.py --seeds 20 --cprofile 25   # top 25 by tottime

Prints, per style, the median (and 10 / 90 % quantiles) of the whole ``generate_scenario`` and
the median of its ``build_town`` part (same seed, so the same town), wall clock and process CPU
time. ``--modules`` times several copies of the package (e.g. a frozen baseline on PYTHONPATH),
interleaved seed by seed, so that a changing machine load hits them alike.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import pstats
import time

import numpy as np


def _time_ms(fn, seed: int) -> tuple[float, float]:
    """(wall, CPU) milliseconds of fn(seed)."""
    w, c = time.perf_counter(), time.process_time()
    fn(seed)
    return (time.perf_counter() - w) * 1e3, (time.process_time() - c) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=30, help="seeds 0..N-1 per style")
    ap.add_argument("--styles", nargs="+", default=["default", "heldout"])
    ap.add_argument("--modules", nargs="+", default=["ntt.data.procedural"], help="packages to time")
    ap.add_argument("--cprofile", type=int, default=0, metavar="K", help="print the top K functions")
    args = ap.parse_args()
    mods = [importlib.import_module(m) for m in args.modules]
    profiler = cProfile.Profile() if args.cprofile else None
    for name in args.styles:
        styles = [getattr(m.TownStyle, name)() for m in mods]
        for m, st in zip(mods, styles, strict=True):
            m.generate_scenario(0, st)  # warm-up (imports, caches)
        total = {m.__name__: [] for m in mods}
        town = {m.__name__: [] for m in mods}
        for seed in range(args.seeds):
            for m, st in zip(mods, styles, strict=True):
                town[m.__name__].append(
                    _time_ms(lambda s, m=m, st=st: m.build_town(np.random.default_rng(s), st), seed)
                )
                if profiler:
                    profiler.enable()
                total[m.__name__].append(_time_ms(lambda s, m=m, st=st: m.generate_scenario(s, st), seed))
                if profiler:
                    profiler.disable()
        for key in total:
            wall, cpu = np.asarray(total[key]).T
            q = np.percentile(wall, [10, 50, 90])
            print(
                f"{key:22s} {name:8s} n={args.seeds}  scenario median {q[1]:6.1f} ms wall "
                f"(p10 {q[0]:.1f}, p90 {q[2]:.1f}), {np.median(cpu):6.1f} ms CPU;  "
                f"town median {np.median(np.asarray(town[key])[:, 0]):5.1f} ms wall"
            )
    if profiler:
        pstats.Stats(profiler).sort_stats("tottime").print_stats(args.cprofile)


if __name__ == "__main__":
    main()
