"""Latency of the planner heads alone (no scene encoder), eval mode, inference_mode.

    .venv/bin/python scripts/benchmark_planner.py --threads 1 --iters 300   # CPU, batch 1, defaults
    .venv/bin/python scripts/benchmark_planner.py --candidates dense        # paper-like candidates
    .venv/bin/python scripts/benchmark_planner.py --threads 1 --frozen      # + TargetPlanner.frozen()
    .venv/bin/python scripts/benchmark_planner.py --device cuda --dim 256 --map-queries 100 \
        --agent-queries 300

The fake scene has ``--centerlines`` confident decoded centerlines (straight lines spread across
the BEV, 60 m long), so the candidate sampler does its full work. ``--candidates`` picks a preset
of conf/model/planner/candidates (default: the CandidateConfig defaults = ``cpu``). ``--frozen``
also times the inference fast path of every traceable target planner (``<name>+frozen``, see
ntt.model.planner.frozen) after checking that its outputs match the eager planner's. Prints per
planner the median and mean latency (ms) and the number of target candidates N_t.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
from omegaconf import OmegaConf

from ntt.model.planner import (
    NoTargetPlanner,
    NTTPlanner,
    TargetCmdPlanner,
    TargetEmbPlanner,
    TargetPlanner,
    VADPlanner,
)

PRESETS = Path(__file__).resolve().parents[1] / "conf" / "model" / "planner" / "candidates"

PLANNERS = {
    "ntt": NTTPlanner,
    "no_target": NoTargetPlanner,
    "target_emb": TargetEmbPlanner,
    "target_cmd": TargetCmdPlanner,
    "vad": VADPlanner,
}


def make_inputs(args: argparse.Namespace, device: torch.device) -> tuple[dict, dict]:
    B, Q_m, Q_a, D = args.batch, args.map_queries, args.agent_queries, args.dim
    g = torch.Generator().manual_seed(0)
    map_logits = torch.zeros(B, Q_m, 5)
    map_logits[:, : args.centerlines, 3] = 20.0  # confident centerlines
    map_logits[:, args.centerlines :, 4] = 20.0  # the rest: no-object
    y = torch.linspace(-12.0, 12.0, max(Q_m, 1))[:Q_m]
    x = torch.linspace(-30.0, 30.0, 20)
    map_points = torch.stack([x.expand(B, Q_m, 20), y[None, :, None].expand(B, Q_m, 20)], dim=-1)
    tokens = torch.randn(B, Q_m + Q_a, D, generator=g)
    scene = {
        "map_tokens": tokens[:, :Q_m],
        "agent_tokens": tokens[:, Q_m:],
        "scene_tokens": tokens,
        "scene_mask": torch.ones(B, Q_m + Q_a, dtype=torch.bool),
        "map_logits": map_logits,
        "map_points": map_points,
    }
    nav = torch.stack([torch.arange(11.0) * 5.0, torch.zeros(11)], dim=-1)
    batch = {
        "nav_path": nav.expand(B, 11, 2).clone(),
        "command": torch.full((B,), 2, dtype=torch.int64),  # LEAK (from GT future)
        "ego_status": torch.zeros(B, 3),  # LEAK (ego status), unused unless use_ego_status
        "ego_future": torch.zeros(B, 6, 3),
        "ego_future_mask": torch.ones(B, 6, dtype=torch.bool),
    }
    move = lambda d: {k: v.to(device) for k, v in d.items()}  # noqa: E731
    return move(scene), move(batch)


def time_planner(planner: torch.nn.Module, scene: dict, batch: dict, iters: int, warmup: int) -> list[float]:
    sync = torch.cuda.synchronize if scene["scene_tokens"].is_cuda else (lambda: None)
    times = []
    with torch.inference_mode():
        for i in range(warmup + iters):
            sync()
            t0 = time.perf_counter()
            planner(scene, batch)
            sync()
            if i >= warmup:
                times.append((time.perf_counter() - t0) * 1e3)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch", type=int, default=1)
    parser.add_argument("--dim", type=int, default=64)
    parser.add_argument("--heads", type=int, default=4)
    parser.add_argument("--map-queries", type=int, default=32)
    parser.add_argument("--agent-queries", type=int, default=32)
    parser.add_argument("--centerlines", type=int, default=6)
    parser.add_argument("--iters", type=int, default=200)
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: leave as is)")
    parser.add_argument("--planners", default=",".join(PLANNERS))
    parser.add_argument("--candidates", default="cpu", help="preset in conf/model/planner/candidates")
    parser.add_argument("--frozen", action="store_true", help="also time TargetPlanner.frozen()")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    scene, batch = make_inputs(args, device)
    print(
        f"device={device} batch={args.batch} dim={args.dim} Q_m={args.map_queries} "
        f"Q_a={args.agent_queries} centerlines={args.centerlines} threads={torch.get_num_threads()} "
        f"candidates={args.candidates}"
    )
    candidates = OmegaConf.to_container(OmegaConf.load(PRESETS / f"{args.candidates}.yaml"))
    for name in args.planners.split(","):
        torch.manual_seed(0)
        cls = PLANNERS[name]
        extra = {"candidates": candidates} if issubclass(cls, TargetPlanner) else {}
        planner = cls(dim=args.dim, num_heads=args.heads, **extra).to(device).eval()
        variants = {name: planner}
        if args.frozen and issubclass(cls, TargetPlanner) and cls.traceable:
            variants[f"{name}+frozen"] = planner.frozen()
        with torch.inference_mode():
            reference = planner(scene, batch)
        for label, variant in variants.items():
            times = time_planner(variant, scene, batch, args.iters, args.warmup)
            with torch.inference_mode():
                out = variant(scene, batch)
            for key, value in reference.items():
                torch.testing.assert_close(out[key], value, rtol=1e-5, atol=1e-5, msg=f"{label} {key}")
            n_t = out["target_candidates"].shape[1] if "target_candidates" in out else 0
            median, mean = statistics.median(times), statistics.fmean(times)
            print(f"{label:18s} median {median:7.3f} ms  mean {mean:7.3f} ms  N_t {n_t}")


if __name__ == "__main__":
    main()
