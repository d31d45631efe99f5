"""Fake samples, scenario runners and split plans for the storage / data-module tests (no scenario
generation). Import as ``from fake_storage import ...`` (tests/ is on sys.path)."""

from __future__ import annotations

import numpy as np

from ntt.data.splits import SplitPlan
from ntt.scenario.errors import DataError
from ntt.scenario.sources import ScenarioJob

BAD_SEED = 13  # fake_runner fails on this seed, as a broken scenario file would


def fake_sample(rng: np.random.Generator, M: int, A: int, meta: tuple[int, int] = (0, 0)) -> dict:
    """A Sample dict with the keys, shapes and dtypes of docs/architecture.md, random values."""
    f32 = np.float32
    return {
        "map_points": rng.normal(size=(M, 20, 2)).astype(f32),
        "map_class": rng.integers(0, 4, M).astype(np.int64),
        "agent_box": rng.normal(size=(A, 5)).astype(f32),
        "agent_vel": rng.normal(size=(A, 2)).astype(f32),
        "agent_class": rng.integers(0, 4, A).astype(np.int64),
        "agent_future": rng.normal(size=(A, 6, 3)).astype(f32),
        "agent_future_mask": np.asfortranarray(rng.random((A, 6)) > 0.3),  # as a transpose gives: F order
        "ego_history": rng.normal(size=(4, 3)).astype(f32),
        "ego_history_mask": np.ones(4, dtype=bool),
        "ego_future": rng.normal(size=(6, 3)).astype(f32),
        "ego_future_mask": rng.random(6) > 0.2,
        "ego_status": rng.normal(size=3).astype(f32),
        "command": np.array(rng.integers(0, 3), dtype=np.int64),
        "turning": np.array(rng.random() > 0.5),
        "nav_path": rng.normal(size=(11, 2)).astype(f32),
        "nav_error": rng.normal(size=3).astype(f32),
        "route_source": np.array(0, dtype=np.int64),
        "raster": (rng.random((8, 120, 60)) > 0.9).astype(np.uint8) * 255,
        "ego_size": np.array([4.084, 1.85], dtype=f32),
        "meta": np.array(meta, dtype=np.int64),
        **fake_exits(rng, int(rng.integers(2, 4)) if rng.random() > 0.5 else 0),
    }


def fake_exits(rng: np.random.Generator, X: int) -> dict:
    """The decision keys of a sample with X exits (X = 0: not a decision sample), one lane each."""
    return {
        "decision": np.array(X > 0),
        "exit_nav": rng.normal(size=(X, 11, 2)).astype(np.float32),
        "exit_lanes": rng.normal(size=(X, 20, 2)).astype(np.float32),
        "exit_lane_exit": np.arange(X, dtype=np.int64),
    }


def fake_runner(job: ScenarioJob, sample_cfg: object) -> list[dict]:
    """1-3 samples per scenario with 0-5 map elements and 0-4 agents, deterministic in the seed."""
    if job.seed == BAD_SEED:
        raise DataError("lane 3 has a single point", file=f"fake_{job.seed}.pkl", scene=f"scene-{job.seed}")
    rng = np.random.default_rng(job.seed)
    return [
        fake_sample(rng, int(rng.integers(0, 6)), int(rng.integers(0, 5)), (job.index, k))
        for k in range(1 + job.seed % 3)
    ]


def fake_plan(n: int, seed0: int = 0, tag: str = "a", skip_bad: bool = False) -> SplitPlan:
    jobs = [ScenarioJob("procedural", "train", i, seed0 + i) for i in range(n)]
    identity = {"fake": tag, "seeds": [seed0, n], "skip_bad": skip_bad}
    return SplitPlan("train", jobs, None, identity, skip_bad=skip_bad, runner=fake_runner)


def expected(plan: SplitPlan) -> list[dict]:
    return [s for job in plan.jobs if job.seed != BAD_SEED for s in fake_runner(job, None)]


def assert_same(read: dict, written: dict) -> None:
    assert sorted(read) == sorted(written)
    for k, v in written.items():
        assert read[k].dtype == v.dtype, k
        assert read[k].shape == v.shape, k
        np.testing.assert_array_equal(read[k], v, err_msg=k)
