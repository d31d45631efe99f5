"""Statistics of a hand-made split: every number worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest
from fake_storage import fake_exits, fake_sample

from ntt.data.splits import SplitPlan
from ntt.data.stats import lane_spacing, split_stats, stats_markdown, stats_rows
from ntt.data.storage import build_split
from ntt.scenario.sources import ScenarioJob
from ntt.vocabulary import CENTERLINE, DIVIDER

# four samples: (turning, command, agents A, map elements M, ego speed, yaw rate, speeds over the
# last two half-seconds of history, nav_error, exits X, the nav path's y at its start and its
# first point's heading: the ego is -y to its left along x)
HAND = [
    (True, 0, 0, 5, 0.2, 0.0, (0.5, 0.25), (-1.0, 2.0, 0.5), 0, (-2.0, 0.0)),
    (False, 1, 1, 5, 2.0, 0.5, (2.0, 2.0), (1.0, -2.0, 0.5), 2, (1.5, 0.0)),
    (False, 2, 2, 5, 3.0, -0.1, (2.0, 3.0), (-3.0, 0.0, 0.1), 0, (-3.0, 0.0)),
    (True, 2, 3, 1, 4.0, 0.0, (5.0, 4.0), (3.0, 4.0, 0.1), 3, (-2.0, np.pi)),  # a path heading -x
]


def hand_runner(job: ScenarioJob, sample_cfg: object) -> list[dict]:
    rng = np.random.default_rng(job.index)
    out = []
    for k, (turning, command, a, m, speed, yaw_rate, (v1, v2), nav_error, exits, (y, heading)) in enumerate(
        HAND[2 * job.index : 2 * job.index + 2]
    ):
        s = fake_sample(rng, m, a, (job.index, k))
        x = -0.5 * np.array([v1 + v2 + 1.0, v1 + v2, v2, 0.0])  # t0 - 1.5 s (any speed), -1 s, -0.5 s, t0
        s.update(
            **fake_exits(rng, exits),
            turning=np.array(turning),
            command=np.array(command, dtype=np.int64),
            ego_status=np.array([speed, 0.0, yaw_rate], dtype=np.float32),
            ego_history=np.stack([x, np.zeros(4), np.zeros(4)], 1).astype(np.float32),
            agent_class=np.arange(a, dtype=np.int64) % 2,  # vehicle, pedestrian, vehicle
            nav_error=np.array(nav_error, dtype=np.float32),
            nav_path=(
                np.array([0.0, y]) + np.outer(np.arange(11.0) * 5, [np.cos(heading), np.sin(heading)])
            ).astype(np.float32),
        )
        out.append(s)
    return out


@pytest.fixture
def hand_split(tmp_path):
    jobs = [ScenarioJob("procedural", "val", i, i) for i in range(2)]
    plan = SplitPlan("val", jobs, None, {"hand": 1}, runner=hand_runner)
    build_split(plan, tmp_path / "val", workers=1, shard_size=2, progress=False)  # 2 shards
    return tmp_path / "val"


def test_split_stats_by_hand(hand_split):
    st = split_stats(hand_split)
    assert st["split"] == "val" and st["scenarios"] == 2 and st["samples"] == 4
    assert st["turning_fraction"] == 0.5
    assert st["decision_fraction"] == 0.5 and st["exits_per_decision_sample"] == 2.5  # exits 2 and 3
    assert st["commands"] == {"right": 1, "left": 1, "straight": 2}
    # agents 0, 1, 2, 3: p50 = 1.5, p95 = 0 + 0.95 * 3 (linear interpolation)
    assert st["agents_per_sample"] == pytest.approx({"mean": 1.5, "p50": 1.5, "p95": 2.85})
    # map elements 5, 5, 5, 1
    assert st["map_elements_per_sample"] == pytest.approx({"mean": 4.0, "p50": 5.0, "p95": 5.0})
    # agents 0, 1 (vehicle), 2 (vehicle, pedestrian), 3 (vehicle, pedestrian, vehicle): 4 / 4, 2 / 4
    assert st["agents_per_class"] == {"vehicle": 1.0, "pedestrian": 0.5, "cyclist": 0.0, "obstacle": 0.0}
    # speeds 0.2, 2, 3, 4: p50 2.5, p90 3 + 0.7, p95 3 + 0.85; 0.2 < 0.5 is stopped
    assert st["ego_speed"] == pytest.approx({"mean": 2.3, "p50": 2.5, "p90": 3.7, "p95": 3.85, "max": 4.0})
    assert st["stopped_fraction"] == 0.25
    # (v2 - v1) / 0.5 s: -0.5, 0, 2, -2; p5 = -2 + 0.15 * 1.5, p95 = 0 + 0.85 * 2
    assert st["ego_accel"] == pytest.approx({"min": -2.0, "p5": -1.775, "p95": 1.7, "max": 2.0})
    # |speed x yaw rate| 0, 1, 0.3, 0: p95 = 0.3 + 0.85 * 0.7
    assert st["ego_lat_accel"] == pytest.approx({"p95": 0.895, "max": 1.0})
    # offsets (left +): 2, -1.5, 3, and -2 (the ego 2 m on the right of a path heading -x)
    assert st["nav_offset"] == pytest.approx({"p10": -1.85, "p50": 0.25, "p90": 2.7}, abs=1e-6)
    assert st["left_of_nav_fraction"] == 0.5
    assert st["nav_backward_fraction"] == 0.25  # the path heading -x
    assert st["nav_error_mean_abs"] == pytest.approx({"lateral_bias": 2.0, "shift": 2.0, "jitter": 0.3})
    assert st["skipped"] == 0


def test_stats_table_and_markdown(hand_split):
    st = split_stats(hand_split)
    empty = {**st, "split": "test", "samples": 0, "turning_fraction": None}
    header, rows = stats_rows([st, empty])
    assert header == ["statistic", "val", "test"]
    by_label = {r[0]: r[1:] for r in rows}
    assert by_label["turning fraction (LEAK: GT future)"] == ["0.500", "-"]
    assert by_label["decision fraction"][0] == "0.500" and by_label["exits / decision sample"][0] == "2.500"
    assert by_label["command straight (LEAK: GT future)"] == ["2", "2"]
    md = stats_markdown([st])
    assert md.splitlines()[0] == "| statistic | val |"
    assert "| agents / sample p95 | 2.850 |" in md
    assert "| ego speed p90 (m/s) | 3.700 |" in md and "| stopped fraction (speed < 0.5 m/s) | 0.250 |" in md


def _line(y0: float, y1: float, x0: float = -30.0, x1: float = 30.0) -> np.ndarray:
    t = np.linspace(0.0, 1.0, 20)[:, None]
    return np.array([x0, y0]) * (1 - t) + np.array([x1, y1]) * t


def test_lane_spacing_by_hand():
    """Sample 0: the ego on the centerline at y = 0.3, an oncoming one at 3.8 and one at -7:
    3.5 m. Sample 1: the nearest centerline 2 m to the side (the ego on none; the divider at
    0 is no centerline): NaN. Sample 2: centerlines at 0 and 0.6 (the same lane), a diagonal
    (45 deg, not parallel) and one at 7 m (farther than a neighbouring lane): NaN."""
    lines = [
        (_line(0.3, 0.3), CENTERLINE),
        (_line(3.8, 3.8, 30.0, -30.0), CENTERLINE),
        (_line(-7.0, -7.0), CENTERLINE),
        (_line(2.0, 2.0), CENTERLINE),
        (_line(0.0, 0.0), DIVIDER),
        (_line(0.0, 0.0), CENTERLINE),
        (_line(0.6, 0.6), CENTERLINE),
        (_line(-10.0, 10.0, -10.0, 10.0), CENTERLINE),
        (_line(7.0, 7.0), CENTERLINE),
    ]
    points = np.stack([p for p, _ in lines])
    cls = np.array([c for _, c in lines])
    got = lane_spacing(points, cls, np.array([0, 3, 5, 9]))
    assert got[0] == pytest.approx(3.5) and np.isnan(got[1:]).all()
    # the oncoming centerline alone beside a lane 4.1 m away on the other side: the nearer wins
    both = np.stack([_line(0.3, 0.3), _line(3.8, 3.8, 30.0, -30.0), _line(-3.8, -3.8)])
    assert lane_spacing(both, np.full(3, CENTERLINE), np.array([0, 3]))[0] == pytest.approx(3.5)


def test_padded_history_frames_give_no_acceleration(hand_split, tmp_path):
    """A sample whose history before t0 - 0.5 s is padded (ego_history_mask False) has no past
    motion to measure: its (v2 - v1) is left out of ego_accel."""

    def padded_runner(job: ScenarioJob, sample_cfg: object) -> list[dict]:
        out = hand_runner(job, sample_cfg)
        out[0]["ego_history_mask"] = np.array([False, False, True, True])  # HAND[0] and HAND[2]
        return out

    jobs = [ScenarioJob("procedural", "val", i, i) for i in range(2)]
    plan = SplitPlan("val", jobs, None, {"hand": 2}, runner=padded_runner)
    build_split(plan, tmp_path / "padded", workers=1, shard_size=2, progress=False)
    st = split_stats(tmp_path / "padded")
    assert st["samples"] == 4
    # HAND[1] and HAND[3] remain: 0 and -2; p5 = -2 + 0.05 * 2, p95 = -2 + 0.95 * 2
    assert st["ego_accel"] == pytest.approx({"min": -2.0, "p5": -1.9, "p95": -0.1, "max": 0.0})
