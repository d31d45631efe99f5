"""Statistics of a hand-made split: every number worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest
from fake_storage import fake_exits, fake_sample

from ntt.data.splits import SplitPlan
from ntt.data.stats import split_stats, stats_markdown, stats_rows
from ntt.data.storage import build_split
from ntt.scenario.sources import ScenarioJob

# four samples: (turning, command, agents A, map elements M, ego speed, nav_error, exits X)
HAND = [
    (True, 0, 0, 5, 1.0, (-1.0, 2.0, 0.5), 0),
    (False, 1, 1, 5, 2.0, (1.0, -2.0, 0.5), 2),
    (False, 2, 2, 5, 3.0, (-3.0, 0.0, 0.1), 0),
    (True, 2, 3, 1, 4.0, (3.0, 4.0, 0.1), 3),
]


def hand_runner(job: ScenarioJob, sample_cfg: object) -> list[dict]:
    rng = np.random.default_rng(job.index)
    out = []
    for k, (turning, command, a, m, speed, nav_error, x) in enumerate(
        HAND[2 * job.index : 2 * job.index + 2]
    ):
        s = fake_sample(rng, m, a, (job.index, k))
        s.update(
            **fake_exits(rng, x),
            turning=np.array(turning),
            command=np.array(command, dtype=np.int64),
            ego_status=np.array([speed, 0.0, 0.0], dtype=np.float32),
            nav_error=np.array(nav_error, dtype=np.float32),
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
    assert st["ego_speed"] == pytest.approx({"mean": 2.5, "p95": 3.85})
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
