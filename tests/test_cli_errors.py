"""User mistakes through the real CLIs (subprocess): one ``<tool>: error: ...`` line on stderr, no
traceback, exit status 1; a multirun (an Optuna search too) lists every failed job, keeps its log
and marks it in the sweep's results table."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
from tiny_run import tiny

BIN = Path(sys.executable).parent


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / args[0]), *args[1:]], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def error_line(proc: subprocess.CompletedProcess, tool: str) -> str:
    """The one error line of a failed run (asserts exit status 1 and no traceback)."""
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr and "Error executing job" not in proc.stderr, proc.stderr[-3000:]
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(f"{tool}: error: ")]
    assert len(lines) == 1, proc.stderr[-3000:]
    return lines[0]


def test_corrupt_scenarionet_pickle_is_one_line_naming_file_cause_and_switch(tmp_path):
    pkl = tmp_path / "pkl"
    pkl.mkdir()
    (pkl / "bad.pkl").write_bytes(b"not a pickle at all")
    args = [f"paths.data_dir={tmp_path / 'data'}", f"paths.log_dir={tmp_path / 'logs'}", "progress=false"]
    args += [
        "data=scenarionet",
        f"data.dir={pkl}",
        "data.splits.test=[bad.pkl]",
        "data.workers=1",
        "split=test",
    ]
    line = error_line(run("ntt-data", *args, cwd=tmp_path), "ntt-data")
    assert (
        str(pkl / "bad.pkl") in line
        and "corrupt or truncated pickle" in line
        and "data.skip_bad=true" in line
    )


@pytest.mark.parametrize(
    ("tool", "extra", "expected"),
    [
        ("ntt-train", ["nav_points=7"], "navigation path length mismatch"),  # refused by check_config
        ("ntt-train", ["resume={notes}"], "resume: not a readable checkpoint"),
        ("ntt-train", ["optimized_metric=test/all/l2_stp3_avg"], "a search optimises a validation metric"),
        ("ntt-eval", ["ckpt_path={notes}"], "{notes}"),
        (  # refused by the class itself as Hydra builds it: named by its config key
            "ntt-train",
            ["experiment=quickstart", "model.planner.use_ego_status=false"],
            "model.planner: NTTPlanner progress_prior reads the ego speed along the path",
        ),
    ],
)
def test_config_and_checkpoint_mistakes_are_one_line(data_root, tmp_path, tool, extra, expected):
    notes = tmp_path / "notes.txt"
    notes.write_text("not a checkpoint\n")
    extra = [e.format(notes=notes) for e in extra]
    common = tiny(data_root, tmp_path) if tool == "ntt-train" else [f"paths.output_dir={tmp_path / 'eval'}"]
    line = error_line(run(tool, *common, *extra, cwd=tmp_path), tool)
    assert expected.format(notes=notes) in line


def test_multirun_reports_every_failed_job_keeps_its_log_and_marks_it(data_root, tmp_path):
    # nav_points=7 and 8 fail at run time (check_config: the data gives m=10); job 0 trains
    proc = run(
        "ntt-train", "-m", "nav_points=10,7,8", "debug=fast_dev_run", *tiny(data_root, tmp_path), cwd=tmp_path
    )
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "ntt-train: 2 job(s) failed:" in proc.stderr
    sweep = tmp_path / "train" / "multirun" / "default"
    for num, m in ((1, 7), (2, 8)):
        assert f"#{num} [nav_points={m}" in proc.stderr and str(sweep / str(num) / "train.log") in proc.stderr
        job_log = (sweep / str(num) / "train.log").read_text()
        assert "navigation path length mismatch" in job_log and "Traceback" in job_log
    rows = list(csv.DictReader((sweep / "results.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "failed", "failed"]
    assert rows[0]["val/all/l2_stp3_avg"] and not rows[0]["error"]
    assert all("navigation path length mismatch" in r["error"] for r in rows[1:])
    assert "failed" in (sweep / "results.md").read_text()


def test_unknown_optimized_metric_is_one_line_listing_the_logged_keys(data_root, tmp_path):
    args = ["experiment=quickstart", "optimized_metric=val/all/target_mis", "debug=fast_dev_run"]
    line = error_line(run("ntt-train", *args, *tiny(data_root, tmp_path), cwd=tmp_path), "ntt-train")
    assert "optimized_metric=val/all/target_mis was not logged (closest: val/all/target_miss" in line
    assert "; the logged validation metrics: " in line and "val/loss, " in line


def test_search_whose_trials_all_fail_lists_them(data_root, tmp_path):
    # the trial stops at its first validation; Optuna then has no completed trial and stops too
    args = ["-m", "hparams_search=target", "experiment=quickstart", "hydra.sweeper.n_trials=1"]
    args += ["optimized_metric=val/all/target_mis", "debug=fast_dev_run"]
    proc = run("ntt-train", *args, *tiny(data_root, tmp_path), cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr[-3000:]
    sweep = tmp_path / "train" / "hparams_search" / "target_quickstart"
    assert "ntt-train: 1 job(s) failed:\n  #0 [stage.weights.target=" in proc.stderr
    assert f"(log: {sweep / '0' / 'train.log'})" in proc.stderr
    assert "not logged" in (sweep / "0" / "train.log").read_text()
    rows = list(csv.DictReader((sweep / "results.csv").open()))
    assert [r["status"] for r in rows] == ["failed"]
    assert rows[0]["error"].startswith("optimized_metric=val/all/target_mis was not logged (closest: ")


def test_ntt_sim_sweep_writes_one_table_and_a_learnt_planner_needs_a_checkpoint(tmp_path):
    args = ["sim.num_routes=1", "sim.route_s=1", "animate=0", "progress=false", f"paths.log_dir={tmp_path}"]
    proc = run("ntt-sim", "-m", "planner=const_vel,expert", *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = list(csv.DictReader((tmp_path / "sim" / "multirun" / "sim" / "results.csv").open()))
    assert [r["planner"] for r in rows] == ["const_vel", "expert"] and all(r["cls"] for r in rows)
    line = error_line(run("ntt-sim", "planner=ntt", *args, cwd=tmp_path), "ntt-sim")
    assert "planner=ntt needs a checkpoint (ckpt_path=)" in line
