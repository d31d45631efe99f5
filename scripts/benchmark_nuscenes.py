"""Time the nuScenes reader on a data root written at nuScenes' scene size (docs/benchmarks.md).

    .venv-nuscenes/bin/python scripts/benchmark_nuscenes.py            # 4 and 16 scenes of 20 s
    .venv-nuscenes/bin/python scripts/benchmark_nuscenes.py --scenes 8

The root comes from ntt.scenario.nuscenes.synthetic (procedural scenes of 20 s: 40 key frames as
a nuScenes scene, the default traffic), written to a temporary folder; the scenes of a root share
one map expansion, so a root of more scenes has a larger map to search (the real maps are city
sized: the per-scene cost's growth with the map is what the two sizes show). Per root it prints
the write time, the tables' load (the devkit's NuScenes), the map expansion's load with its
record index (once per map and process), and per scene (medians) the
conversion (read_nuscenes: tracks, map crop, CAN bus, route, cameras) and the sample building
(pad_history, the VAD protocol), and the estimate for v1.0-trainval's 850 scenes per worker.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from ntt.sample.builder import build_samples
from ntt.sample.config import SampleConfig
from ntt.scenario.nuscenes import devkit
from ntt.scenario.nuscenes.reader import NuScenesConfig, read_nuscenes
from ntt.scenario.nuscenes.synthetic import procedural_scenarios, write_nuscenes_root

TRAINVAL_SCENES = 850


def bench(num_scenes: int, duration_s: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scenes = procedural_scenarios(num_scenes, duration_s=duration_s)
        t = time.perf_counter()
        write_nuscenes_root(root, scenes)
        write_s = time.perf_counter() - t
        devkit.open_root.cache_clear()
        t = time.perf_counter()
        handles = devkit.open_root(str(root), "v1.0-mini")
        load_s = time.perf_counter() - t
        t = time.perf_counter()
        handles.index(handles.nusc.log[0]["location"])  # the map expansion and its record index
        index_s = time.perf_counter() - t
        cfg = NuScenesConfig(dataroot=str(root))
        read, build, samples = [], [], 0
        for name, _ in scenes:
            t = time.perf_counter()
            scn = read_nuscenes(cfg, name)
            read.append(time.perf_counter() - t)
            t = time.perf_counter()
            samples += len(build_samples(scn, SampleConfig(pad_history=True, status_window_s=1.0)))
            build.append(time.perf_counter() - t)
    per_scene = statistics.median(read) + statistics.median(build)
    return {
        "scenes": num_scenes,
        "write_s": write_s,
        "load_s": load_s,
        "index_s": index_s,
        "read_s": statistics.median(read),
        "build_s": statistics.median(build),
        "samples": samples,
        "trainval_min": TRAINVAL_SCENES * per_scene / 60.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", type=int, nargs="+", default=[4, 16], help="scenes per data root")
    parser.add_argument("--duration", type=float, default=20.0, help="scene length (s)")
    args = parser.parse_args()
    columns = ("scenes", "write (s)", "tables load (s)", "map + index (s)", "convert / scene (s)")
    columns += ("samples / scene (s)",)
    columns += ("samples", "850 scenes, 1 worker (min)")
    print("| " + " | ".join(columns) + " |")
    print("|---" * len(columns) + "|")
    for n in args.scenes:
        r = bench(n, args.duration)
        cells = (
            r["scenes"],
            f"{r['write_s']:.1f}",
            f"{r['load_s']:.2f}",
            f"{r['index_s']:.2f}",
            f"{r['read_s']:.2f}",
        )
        cells += (f"{r['build_s']:.2f}", r["samples"], f"{r['trainval_min']:.0f}")
        print("| " + " | ".join(str(c) for c in cells) + " |")


if __name__ == "__main__":
    main()
