"""Benchmark the data pipeline; the numbers go into docs/benchmarks.md.

    .venv/bin/python scripts/benchmark_data.py --scenarios 6 --repeats 3 --out results/benchmark_data.json

1. generation only: procedural scenarios per second (generate_scenario + validate), one process;
2. full pipeline per core: samples per second (scenario + samples incl. raster), one process;
3. loading: samples per second from the shard cache through a DataLoader (batch 32, shuffled,
   collate included), 2 workers and 0 workers, as NTTDataModule ships batches (raster uint8,
   made float on the device) and with the raster made float32 on the CPU in the main process;
   steady state: persistent workers, each repeat one full pass over a cache of
   >= ``--load-samples`` samples after one warm-up pass.
Each number is the median of ``--repeats`` repeats. Uses conf/data/procedural.yaml's data set.
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import torch
from omegaconf import OmegaConf

from ntt.data.dataset import ShardDataset, collate_samples, raster_to_float
from ntt.data.splits import job_samples, split_plan
from ntt.data.storage import build_split
from ntt.paths import REPO_ROOT
from ntt.scenario.sources import make_scenario


def data_config(num_train: int) -> dict:
    cfg = OmegaConf.load(REPO_ROOT / "conf" / "data" / "procedural.yaml")
    cfg.cache_root, cfg.seed, cfg.num_train = "unused", 0, num_train  # keys that refer to the root config
    return OmegaConf.to_container(cfg, resolve=True)


def bench_generation(cfg: dict, n: int, repeats: int) -> dict:
    rates = []
    for r in range(repeats):
        plan = split_plan({**cfg, "seed_base": {**cfg["seed_base"], "train": r * n}}, "train")
        start = time.perf_counter()
        for job in plan.jobs:
            make_scenario(job)
        rates.append(n / (time.perf_counter() - start))
    return {"scenarios_per_s": statistics.median(rates), "scenarios": n}


def bench_pipeline(cfg: dict, n: int, repeats: int) -> dict:
    rates = []
    for r in range(repeats):
        plan = split_plan({**cfg, "seed_base": {**cfg["seed_base"], "train": 10_000 + r * n}}, "train")
        start = time.perf_counter()
        count = sum(len(job_samples(job, plan.sample_cfg)) for job in plan.jobs)
        rates.append(count / (time.perf_counter() - start))
    return {"samples_per_s_per_core": statistics.median(rates), "samples_per_scenario": count / n}


def bench_loading(cfg: dict, load_samples: int, repeats: int, workdir: Path) -> dict:
    plan = split_plan(cfg, "train")
    build_split(plan, workdir / "train", workers=None, progress=False)
    ds = ShardDataset(workdir / "train")
    if len(ds) < load_samples:
        raise SystemExit(
            f"cache has {len(ds)} samples < --load-samples {load_samples}: raise --load-scenarios"
        )
    out = {"cache_samples": len(ds)}
    for workers in (2, 0):
        loader = make_loader(ds, workers)
        for to_float in (False, True):
            rates = []
            for r in range(repeats + 1):
                start, n = time.perf_counter(), 0
                for batch in loader:
                    n += len(raster_to_float(batch)["raster"] if to_float else batch["raster"])
                if r:  # the first pass warms up workers and the page cache
                    rates.append(n / (time.perf_counter() - start))
            key = f"samples_per_s_{workers}_workers" + ("_float_raster_on_cpu" if to_float else "")
            out[key] = statistics.median(rates)
    return out


def make_loader(ds: ShardDataset, workers: int) -> torch.utils.data.DataLoader:
    return torch.utils.data.DataLoader(
        ds,
        batch_size=32,
        shuffle=True,
        num_workers=workers,
        persistent_workers=workers > 0,
        collate_fn=functools.partial(collate_samples, float_raster=False),
        generator=torch.Generator().manual_seed(0),
    )


def machine() -> dict:
    lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next(
        (ln.split(":", 1)[1].strip() for ln in lscpu.splitlines() if ln.startswith("Model name")), "?"
    )
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    return {
        "nproc": nproc,
        "cpu": model,
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", type=int, default=6, help="scenarios per repeat for 1. and 2.")
    ap.add_argument("--load-scenarios", type=int, default=100, help="scenarios in the cache for 3.")
    ap.add_argument(
        "--load-samples", type=int, default=3000, help="fewest samples the loading cache must hold"
    )
    ap.add_argument("--repeats", type=int, default=3, help="repeats; the median is reported")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    args = ap.parse_args()
    if args.repeats < 1 or args.scenarios < 1:
        raise SystemExit("--repeats and --scenarios must be >= 1")
    cfg = data_config(args.scenarios)
    results = {"machine": machine(), "repeats": args.repeats}
    results["generation"] = bench_generation(cfg, args.scenarios, args.repeats)
    results["pipeline"] = bench_pipeline(cfg, args.scenarios, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        results["loading"] = bench_loading(
            data_config(args.load_scenarios), args.load_samples, args.repeats, Path(tmp)
        )
    text = json.dumps(results, indent=1)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
