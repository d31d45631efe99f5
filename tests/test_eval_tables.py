"""Results tables (mean ± sample std over seeds) and the robustness curves, on hand-worked values."""

from __future__ import annotations

import math

import pytest

from ntt.evaluation.robustness import curves, family_of, perturbation_grid
from ntt.evaluation.tables import Column, format_cell, markdown_table, mean_std, subset_table, write_long_csv
from ntt.planning.nav_perturb import NavPerturbation


def test_mean_std_is_the_sample_std_and_skips_nan():
    mean, std, n = mean_std([1.0, 3.0, math.nan])
    assert (mean, n) == (2.0, 2)
    assert std == pytest.approx(math.sqrt(2.0))  # ddof = 1: ((1-2)^2 + (3-2)^2) / (2-1) = 2
    assert math.isnan(mean_std([5.0])[1]) and mean_std([])[2] == 0


def test_format_cell():
    assert format_cell(2.0, math.sqrt(2.0), 2, 2) == "2.00 ± 1.41"
    assert format_cell(0.5, math.nan, 1, 3) == "0.500"
    assert format_cell(math.nan, math.nan, 0, 2) == "–"


def test_markdown_table_rows_columns_and_subsets():
    runs = {
        "ntt": [{"all/l2_1s": 1.0, "turning/l2_1s": 4.0}, {"all/l2_1s": 3.0, "turning/l2_1s": 6.0}],
        "const_vel": [{"all/l2_1s": 2.5}],
    }
    table = markdown_table(runs, [Column("l2_1s", "L2 1s"), Column("missing", "x")])
    lines = table.strip().splitlines()
    assert lines[0] == "| planner | L2 1s | x | runs |"
    assert lines[2] == "| ntt | 2.00 ± 1.41 | – | 2 |"
    assert lines[3] == "| const_vel | 2.50 | – | 1 |"
    turning = markdown_table(runs, [Column("l2_1s", "L2 1s")], subset="turning")
    assert "| ntt | 5.00 ± 1.41 | 2 |" in turning and "| const_vel | – | 1 |" in turning
    by_subset = subset_table(runs, "l2_1s", ["all", "turning"])
    assert "| ntt | 2.00 ± 1.41 | 5.00 ± 1.41 | 2 |" in by_subset
    counts = markdown_table({"ntt": [{"all/n": 384.0}]}, [Column("n", "samples", digits=0)], digits=3)
    assert "| ntt | 384 | 1 |" in counts  # a column's own decimals


def test_long_csv_has_one_row_per_value(tmp_path):
    path = write_long_csv(
        tmp_path / "raw.csv", [{"planner": "ntt", "seed": 0, "metrics": {"a": 1.0, "b": 2.5}}]
    )
    rows = path.read_text().strip().splitlines()
    assert rows == ["planner,seed,metric,value", "ntt,0,a,1.0", "ntt,0,b,2.5"]


def test_robustness_grid_and_curves_put_the_clean_value_at_zero_of_every_family():
    grid = perturbation_grid(lateral=(1.0, 2.0), longitudinal=(5.0,), dropped=(2,), wrong_turn=True)
    assert [family_of(p) for p in grid] == [
        (None, 0.0),
        ("lateral", 1.0),
        ("lateral", 2.0),
        ("longitudinal", 5.0),
        ("dropped", 2.0),
        ("wrong_turn", 1.0),
        ("exit_swap", 1.0),
    ]
    assert grid[-1].name == "exit_swap" and not grid[-1].moves_path
    records = [
        {"planner": "ntt", "perturbation": p, "metrics": {"m": float(i) + s}}
        for i, p in enumerate(grid)
        for s in (0.0, 2.0)
    ]
    c = curves(records, "m")["ntt"]
    assert c["lateral"] == [
        (0.0, 1.0, pytest.approx(math.sqrt(2.0))),
        (1.0, 2.0, pytest.approx(math.sqrt(2.0))),
        (2.0, 3.0, pytest.approx(math.sqrt(2.0))),
    ]
    assert c["wrong_turn"][0][:2] == (0.0, 1.0) and c["wrong_turn"][1][:2] == (1.0, 6.0)
    assert c["exit_swap"][0][:2] == (0.0, 1.0) and c["exit_swap"][1][:2] == (1.0, 7.0)
    with pytest.raises(ValueError, match="more than one"):
        family_of(NavPerturbation(lateral_m=1.0, drop_points=2))
