"""Time the camera rendering of the sample builder: samples/s with the cameras on and off.

    .venv/bin/python scripts/benchmark_cameras.py --scenarios 4 --repeats 5

Builds ``--scenarios`` procedural scenarios once (seeds 0..N-1, ``TownStyle.default()``,
``TrafficConfig()``), then, per repeat, builds every sample of every scenario with
``SampleConfig()`` (cameras off) and with ``SampleConfig(cameras=CameraConfig(enabled=True))``
(the default six 96 x 176 images, noise on), interleaved so that a load change hits both alike.
Prints the median (min, max) over repeats of each in samples/s, the cameras' own rate (samples
over the extra time they take) and their share of the time with cameras on. One process, one
thread of numpy work: the rates are per core.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ntt.sample.builder import build_samples
from ntt.sample.config import CameraConfig, SampleConfig
from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario


def _seconds(scenarios: list, cfg: SampleConfig) -> tuple[float, int]:
    start, count = time.perf_counter(), 0
    for i, scn in enumerate(scenarios):
        count += len(build_samples(scn, cfg, i, 0))
    return time.perf_counter() - start, count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", type=int, default=4, help="procedural seeds 0..N-1")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    scenarios = [generate_scenario(s, TownStyle.default(), TrafficConfig()) for s in range(args.scenarios)]
    configs = {"off": SampleConfig(), "on": SampleConfig(cameras=CameraConfig(enabled=True))}
    for cfg in configs.values():
        build_samples(scenarios[0], cfg, 0, 0)  # warm-up (imports, the rig's geometry)
    seconds: dict[str, list[float]] = {name: [] for name in configs}
    for _ in range(args.repeats):
        for name, cfg in configs.items():
            s, count = _seconds(scenarios, cfg)
            seconds[name].append(s)
    off, on = np.array(seconds["off"]), np.array(seconds["on"])
    cams = on - off
    cfg = configs["on"].cameras
    size = f"6 x {cfg.height} x {cfg.width}"
    print(f"{count} samples of {args.scenarios} scenarios x {args.repeats} repeats, images {size}")
    print("| build | samples/s (median) | min | max |")
    print("|---|---|---|---|")
    for name, t in (("cameras off", off), ("cameras on", on), ("cameras alone (on - off)", cams)):
        rate = count / t
        print(f"| {name} | {np.median(rate):.0f} | {rate.min():.0f} | {rate.max():.0f} |")
    print(f"cameras' share of the build with cameras on: {np.median(cams / on):.0%}")


if __name__ == "__main__":
    main()
