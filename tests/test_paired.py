"""Paired bootstrap differences on hand-made scores: the mean, pairing, seeds, NaN, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from ntt.evaluation.paired import paired_bootstrap, paired_table


def test_a_constant_shift_has_a_zero_width_interval_at_the_shift():
    b = np.random.default_rng(0).normal(2.0, 1.0, size=(1, 200))
    d = paired_bootstrap(b + 0.25, b)
    assert d.mean == pytest.approx(0.25) and d.low == pytest.approx(0.25) and d.high == pytest.approx(0.25)
    assert d.excludes_zero and d.samples == 200 and d.seeds == (1, 1)
    # with several seeds, A's and B's seeds are drawn independently: their spread widens the interval
    b3 = b + np.array([[0.0], [1.0], [2.0]])
    d3 = paired_bootstrap(b3 + 0.25, b3)
    assert d3.mean == pytest.approx(0.25) and d3.low < 0.25 < d3.high and d3.seeds == (3, 3)


def test_pairing_cancels_what_the_samples_share():
    # samples vary by +-5 m between each other, A is 0.1 m better on every one up to +-0.05 m noise
    rng = np.random.default_rng(1)
    hard = rng.uniform(0.0, 10.0, size=500)
    a, b = hard - 0.1 + rng.normal(0.0, 0.05, 500), hard.copy()
    d = paired_bootstrap(a, b)
    assert d.high < 0.0 and d.high - d.low < 0.02  # paired: +-0.005 m, not the +-0.25 m of unpaired means
    unpaired = paired_bootstrap(a, np.roll(b, 1))  # the same values, pairs broken
    assert unpaired.high - unpaired.low > 10 * (d.high - d.low) and not unpaired.excludes_zero


def test_seed_to_seed_variation_widens_the_interval():
    # A's two seeds are B + 1 and B - 1 on every sample: the mean difference is 0, and resampling
    # the two seeds gives -1, 0, +1 with probabilities 1/4, 1/2, 1/4, so the 95 % interval is [-1, 1]
    b = np.random.default_rng(2).normal(0.0, 1.0, size=(1, 100))
    d = paired_bootstrap(np.concatenate([b + 1.0, b - 1.0]), b)
    assert d.mean == pytest.approx(0.0, abs=1e-12)
    assert d.low == pytest.approx(-1.0) and d.high == pytest.approx(1.0) and not d.excludes_zero


def test_samples_a_run_did_not_score_are_left_out_of_both():
    a = np.array([[1.0, np.nan, 3.0, 5.0], [1.0, 2.0, 3.0, np.nan]])
    b = np.array([0.0, 100.0, 1.0, 100.0])  # one seed as (N,)
    d = paired_bootstrap(a, b)
    assert d.samples == 2 and d.mean == pytest.approx(1.5)  # samples 0 and 2: differences 1 and 2
    assert 1.0 <= d.low <= d.high <= 2.0
    assert paired_bootstrap(a, b, seed=5) == paired_bootstrap(a, b, seed=5)  # seeded


def test_mismatched_or_empty_scores_are_errors():
    with pytest.raises(ValueError, match="same samples"):
        paired_bootstrap(np.zeros((2, 5)), np.zeros((2, 6)))
    with pytest.raises(ValueError, match="no sample"):
        paired_bootstrap(np.full(3, np.nan), np.zeros(3))
    with pytest.raises(ValueError, match="level"):
        paired_bootstrap(np.zeros(3), np.zeros(3), level=1.0)


def run(l2: list[float], col: list[float], turning: list[bool]) -> dict[str, list]:
    return {"l2": l2, "col_rate": col, "in_all": [True] * len(l2), "in_turning": turning}


def test_paired_table_rows_subsets_scales_and_missing_scores():
    turning = [True, True, False, False]
    runs = {
        "ntt": [run([1.0, 2.0, 9.0, 9.0], [0.0, 0.0, 0.5, 0.5], turning)] * 2,
        "no_target": [run([1.5, 2.5, 0.0, 0.0], [0.1, 0.1, 0.0, 0.0], turning)],
        "old": [{}],  # a cached evaluation without per-sample scores
    }
    rows = [
        ("ntt", "no_target", "turning", "l2"),
        ("ntt", "no_target", "turning", "col_rate"),
        ("ntt", "no_target", "all", "col_rate"),
        ("ntt", "old", "all", "l2"),
        ("ntt", "no_target", "decision", "l2"),
    ]
    lines = paired_table(runs, rows).splitlines()
    assert len(lines) == 2 + len(rows)
    # turning samples 0 and 1: ntt 0.5 m lower on both, 10 points lower collision (in %)
    assert (
        "| ntt - no_target | turning | L2 up to 3 s (m) | -0.500 [-0.500, -0.500] | 2 | 2, 1 | ntt lower |"
        in lines
    )
    assert (
        "| turning | box collision up to 3 s (%) | -10.000 [-10.000, -10.000] | 2 | 2, 1 | ntt lower |"
        in lines[3]
    )
    assert "| all | box collision up to 3 s (%) | +20.000 [" in lines[4] and lines[4].endswith("|")
    assert "no per-sample scores" in lines[5] and "subset not scored" in lines[6]
