"""Throughput (samples/s) of the evaluation metrics: the whole EvalSuite and each metric family.

    .venv/bin/python scripts/benchmark_metrics.py                   # CPU, B = 32, default model sizes
    .venv/bin/python scripts/benchmark_metrics.py --paper           # Q_m = 100, Q_a = 300
    .venv/bin/python scripts/benchmark_metrics.py --device cuda --repeats 50

Inputs: a random collated batch (tests/fake_batch.py) of ``--batch`` samples with ``--map-elements``
GT map elements and ``--agents`` GT agents (padded sizes of a batch of 32 of the default data:
p95 of 28-31 elements and 19-20 agents per sample, docs/benchmarks.md), and fake model outputs
near the GT with Q_m / Q_a queries from conf/model/map_decoder and agent_decoder (``maptr`` /
``detr``, or the ``*_paper`` sizes with ``--paper``). Each family is timed on ``update`` of one
batch (median of ``--repeats`` after ``--warmup``), the suite on ``update`` over its 6 subsets;
``compute`` of the suite after all its updates is timed once. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import shlex
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from fake_batch import fake_batch  # noqa: E402

from ntt.metrics.detection_ap import DetectionAP  # noqa: E402
from ntt.metrics.heading import HeadingError  # noqa: E402
from ntt.metrics.map_ap import MapAP  # noqa: E402
from ntt.metrics.motion import MotionMetrics  # noqa: E402
from ntt.metrics.offroad import OffRoad  # noqa: E402
from ntt.metrics.planning import PlanCollision, PlanL2  # noqa: E402
from ntt.metrics.suite import EvalSuite  # noqa: E402
from ntt.metrics.target import TargetError  # noqa: E402

CONF = ROOT / "conf" / "model"


def query_counts(paper: bool) -> tuple[int, int]:
    """(Q_m, Q_a) of the default (or paper-size) map and agent decoder configs."""
    suffix = "_paper" if paper else ""
    q_m = OmegaConf.load(CONF / "map_decoder" / f"maptr{suffix}.yaml").num_queries
    q_a = OmegaConf.load(CONF / "agent_decoder" / f"detr{suffix}.yaml").num_queries
    return int(q_m), int(q_a)


def make_inputs(args: argparse.Namespace, q_m: int, q_a: int) -> tuple[dict, dict]:
    """(outputs, batch): a fake batch and model outputs near its GT (every suite key)."""
    B, M, A = args.batch, args.map_elements, args.agents
    batch = fake_batch(B=B, M=M, A=A, seed=0)
    g = torch.Generator().manual_seed(1)
    batch["turning"] = torch.rand(B, generator=g) > 0.6  # LEAK stand-in: subset selection only
    batch["command"] = torch.randint(0, 3, (B,), generator=g)  # LEAK stand-in
    batch["map_class"][:, : M // 3] = 1  # a third of the elements are road boundaries
    gt = batch["ego_future"]
    rep_m, rep_a = -(-q_m // M), -(-q_a // A)
    agent_box = batch["agent_box"].repeat(1, rep_a, 1)[:, :q_a]
    fut = batch["agent_future"].repeat(1, rep_a, 1, 1)[:, :q_a, :, :2]
    outputs = {
        "plan": gt[..., :2] + torch.randn(B, 6, 2, generator=g),
        "target_point": gt[:, -1, :2] + torch.randn(B, 2, generator=g),
        "map_points": batch["map_points"].repeat(1, rep_m, 1, 1)[:, :q_m]
        + 0.5 * torch.randn(B, q_m, 20, 2, generator=g),
        "map_logits": torch.randn(B, q_m, 5, generator=g),
        "agent_box": agent_box + torch.cat([torch.randn(B, q_a, 2, generator=g), torch.zeros(B, q_a, 3)], -1),
        "agent_logits": torch.randn(B, q_a, 5, generator=g) * 2,
        "motion_modes": fut[:, :, None] + torch.randn(B, q_a, 6, 6, 2, generator=g),
        "motion_scores": torch.randn(B, q_a, 6, generator=g),
    }
    move = lambda d: {k: v.to(args.device) for k, v in d.items()}  # noqa: E731
    return move(outputs), move(batch)


def families(o: dict, b: dict) -> dict[str, tuple[object, Callable[[object], None]]]:
    """Metric family -> (metric, one update of it on the batch)."""
    plan, gt, gm = o["plan"], b["ego_future"], b["ego_future_mask"]
    agents = (b["agent_box"], b["agent_future"], b["agent_future_mask"], b["agent_mask"])
    road = (b["raster"][:, 0], b["map_points"], b["map_class"], b["map_mask"])
    gt_agents = (b["agent_box"], b["agent_class"])
    motion = (o["agent_box"], o["agent_logits"], o["motion_modes"], o["motion_scores"], *gt_agents)
    return {
        "l2 (PlanL2)": (PlanL2(), lambda m: m.update(plan, gt, gm)),
        "col_box (PlanCollision box)": (PlanCollision(mode="box"), lambda m: m.update(plan, gt, gm, *agents)),
        "col_vad (PlanCollision vad)": (
            PlanCollision(mode="vad"),
            lambda m: m.update(plan, gt, gm, *agents, agent_class=b["agent_class"]),
        ),
        "offroad + boundary_cross": (OffRoad(), lambda m: m.update(plan, gt, gm, *road)),
        "heading": (HeadingError(), lambda m: m.update(plan, gt, gm, b["nav_path"])),
        "target": (TargetError(), lambda m: m.update(o["target_point"], gt, gm)),
        "map AP": (
            MapAP(),
            lambda m: m.update(
                o["map_points"], o["map_logits"], b["map_points"], b["map_class"], b["map_mask"]
            ),
        ),
        "detection AP": (
            DetectionAP(),
            lambda m: m.update(o["agent_box"], o["agent_logits"], *gt_agents, b["agent_mask"]),
        ),
        "motion": (
            MotionMetrics(),
            lambda m: m.update(*motion, b["agent_future"], b["agent_future_mask"], b["agent_mask"]),
        ),
    }


def median_seconds(fn: Callable[[], None], repeats: int, warmup: int, cuda: bool) -> float:
    sync = torch.cuda.synchronize if cuda else (lambda: None)
    times = []
    for i in range(warmup + repeats):
        sync()
        t0 = time.perf_counter()
        fn()
        sync()
        if i >= warmup:
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--map-elements", type=int, default=32, help="padded GT map elements M")
    parser.add_argument("--agents", type=int, default=24, help="padded GT agents A")
    parser.add_argument(
        "--paper", action="store_true", help="paper-size Q_m / Q_a (maptr_paper / detr_paper)"
    )
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: leave as is)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    q_m, q_a = query_counts(args.paper)
    outputs, batch = make_inputs(args, q_m, q_a)
    cuda = torch.device(args.device).type == "cuda"
    print(f"`{shlex.join(['.venv/bin/python', 'scripts/benchmark_metrics.py', *sys.argv[1:]])}`\n")
    print(
        f"device={args.device} B={args.batch} M={args.map_elements} A={args.agents} Q_m={q_m} Q_a={q_a} "
        f"threads={torch.get_num_threads()} repeats={args.repeats} (median)\n"
    )
    print("| metric | update ms / batch | samples/s |")
    print("|---|---:|---:|")
    with torch.inference_mode():
        for name, (metric, update) in families(outputs, batch).items():
            metric.to(args.device)
            s = median_seconds(lambda: update(metric), args.repeats, args.warmup, cuda)  # noqa: B023
            print(f"| {name} | {1e3 * s:.2f} | {args.batch / s:.0f} |")
        suite = EvalSuite().to(args.device)
        s = median_seconds(lambda: suite.update(outputs, batch), args.repeats, args.warmup, cuda)
        print(f"| **EvalSuite** (all 6 subsets, every family) | {1e3 * s:.2f} | {args.batch / s:.0f} |")
        t0 = time.perf_counter()
        suite.compute()
        n = (args.repeats + args.warmup) * args.batch
        print(f"\nEvalSuite.compute() after {n} samples: {1e3 * (time.perf_counter() - t0):.1f} ms")


if __name__ == "__main__":
    main()
