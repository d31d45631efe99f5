"""Benchmark the model on this machine: training throughput, latency, FLOPs, matmul efficiency.

    .venv/bin/python scripts/benchmark_model.py                 # CPU default sizes, with the planner
    .venv/bin/python scripts/benchmark_model.py --paper         # paper sizes (D=256, Q_m=100, Q_a=300)
    .venv/bin/python scripts/benchmark_model.py --planner none  # scene encoder + decoders only

Measures, on random batches of the collated format (tests/fake_batch.py):
  (times are medians over repeats after warm-up calls)
  * train samples/s: forward + perception losses (map, agent, motion; with Hungarian matching)
    + plan L1 + backward + AdamW step, at ``--batch`` (32);
  * batch-1 inference latency (eval, no_grad) of the scene part (encoder + decoders) and of the
    whole model with the planner;
  * FLOPs per sample (torch.utils.flop_counter.FlopCounterMode: matmuls / convs / attention only),
    forward at batch 1 and forward + backward per sample at ``--batch``;
  * the machine's dense matmul FLOP/s (1024^3 float32) and the fraction of it the training step
    achieves.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from torch.utils.flop_counter import FlopCounterMode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from fake_batch import fake_batch  # noqa: E402

from ntt.losses.agent_loss import AgentDetectionLoss  # noqa: E402
from ntt.losses.map_loss import MapDetectionLoss  # noqa: E402
from ntt.losses.motion_loss import MotionLoss  # noqa: E402

PAPER = ["model=paper"]  # conf/model/paper.yaml: D = 256 and the paper-size encoder / decoders


def build_model(paper: bool, planner: str) -> torch.nn.Module:
    overrides = list(PAPER) if paper else []
    if planner == "none":
        overrides.append("~model/planner")
    else:
        overrides.append(f"model/planner={planner}")
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        cfg = compose("train", overrides=overrides)
    return instantiate(cfg.model)


def timed(fn, repeats: int, warmup: int = 3) -> float:
    """Median seconds per call of ``fn`` after ``warmup`` calls (the median resists load spikes
    from other processes; the first calls pay one-off kernel set-up)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def matmul_flops(n: int = 1024, repeats: int = 20) -> float:
    """Dense float32 matmul FLOP/s of an n^3 product."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    return 2 * n**3 / timed(lambda: a @ b, repeats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--paper", action="store_true", help="paper-size encoder and decoders")
    ap.add_argument("--planner", default="ntt", help="conf/model/planner name, or 'none'")
    ap.add_argument("--batch", type=int, default=32, help="training batch size")
    ap.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    ap.add_argument("--repeats", type=int, default=5, help="timed training steps")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    model = build_model(args.paper, args.planner)
    losses = [MapDetectionLoss(), AgentDetectionLoss(), MotionLoss()]
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    batch = fake_batch(B=args.batch, M=12, A=12)
    with_planner = model.planner is not None

    def train_step() -> None:
        out = model(batch)
        total = sum(v for loss in losses for v in loss(out, batch).values())
        if with_planner:
            total = total + (out["plan"] - batch["ego_future"][..., :2]).abs().mean()
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()

    model.train()
    step_s = timed(train_step, args.repeats)
    with FlopCounterMode(display=False) as fc:
        train_step()
    train_flops = fc.get_total_flops() / args.batch

    model.eval()
    one = fake_batch(B=1, M=12, A=12)
    with torch.no_grad():
        scene_ms = 1e3 * timed(lambda: model(one, run_planner=False), 20, warmup=10)
        full_ms = 1e3 * timed(lambda: model(one), 20, warmup=10) if with_planner else float("nan")
    with FlopCounterMode(display=False) as fc:  # grad mode on: FlopCounterMode's module tracker needs it
        model(one)
    infer_flops = fc.get_total_flops()

    peak = matmul_flops()
    sps = args.batch / step_s
    n_params = sum(p.numel() for p in model.parameters())
    size = "paper" if args.paper else "cpu-default"
    print(f"config: {size}, planner={args.planner}, threads={args.threads}")
    print(f"parameters: {n_params / 1e6:.2f} M")
    print(
        f"train (fwd+losses+bwd+AdamW), batch {args.batch}: {sps:.1f} samples/s, {1e3 * step_s:.0f} ms/step"
    )
    print(f"inference latency, batch 1: scene {scene_ms:.1f} ms, with planner {full_ms:.1f} ms")
    print(f"FLOPs/sample: forward {infer_flops / 1e9:.3f} G, train (fwd+bwd) {train_flops / 1e9:.3f} G")
    print(f"dense matmul 1024^3: {peak / 1e9:.0f} GFLOP/s; training reaches {sps * train_flops / peak:.1%}")


if __name__ == "__main__":
    main()
