"""The closed-loop step of scripts/reproduce_paper.py: one ntt-sim run per checkpoint (cached) and
the agreement of the open- and closed-loop rankings."""

from __future__ import annotations

import importlib.util

import pytest

from ntt.paths import REPO_ROOT


@pytest.fixture(scope="module")
def repro():
    spec = importlib.util.spec_from_file_location(
        "reproduce_paper", REPO_ROOT / "scripts" / "reproduce_paper.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _runs(l2: dict[str, float], cls: dict[str, float]) -> dict:
    return {
        "test": {p: [{"all/l2_stp3_avg": v}] for p, v in l2.items()},
        "closed_loop": {p: [{"all/cls": v}] for p, v in cls.items()},
    }


def test_rank_agreement_is_spearmans_rho_of_l2_and_cls(repro):
    same = repro.rank_agreement(
        _runs({"a": 0.5, "b": 0.7, "c": 0.9}, {"a": 0.8, "b": 0.4, "c": 0.1}), ["a", "b", "c"]
    )
    assert "rho between the two rankings: 1.00" in same and "best first): a, b, c" in same
    flipped = repro.rank_agreement(
        _runs({"a": 0.5, "b": 0.7, "c": 0.9}, {"a": 0.1, "b": 0.4, "c": 0.8}), ["a", "b", "c"]
    )
    assert "rho between the two rankings: -1.00" in flipped and "(CLS, best first): c, b, a" in flipped
    # one swap of neighbours among 4: rho = 1 - 6 * 2 / 60 = 0.8
    four = _runs({"a": 1, "b": 2, "c": 3, "d": 4}, {"a": 0.9, "b": 0.5, "c": 0.6, "d": 0.1})
    assert "rho between the two rankings: 0.80" in repro.rank_agreement(four, ["a", "b", "c", "d"])


def test_closed_loop_runs_ntt_sim_once_and_reads_its_metrics(repro, e2e_ckpt, tmp_path):
    out = tmp_path / "sim" / "ntt_seed0"
    metrics = repro.closed_loop(e2e_ckpt, None, 2, out)
    assert metrics["all/routes"] == 2 and 0.0 <= metrics["all/cls"] <= 1.0
    stamp = (out / "metrics.json").stat().st_mtime_ns
    assert repro.closed_loop(e2e_ckpt, None, 2, out) == metrics  # cached: not simulated again
    assert (out / "metrics.json").stat().st_mtime_ns == stamp
    expert = repro.closed_loop(e2e_ckpt, "expert", 2, tmp_path / "sim" / "expert")
    assert expert["all/cls"] > 0.9
