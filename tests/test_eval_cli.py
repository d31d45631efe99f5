"""``ntt-eval`` (and ``ntt-viz``) as a user runs them: another data set by its conf/data group,
and user mistakes ending in one line naming the file, exit status 1, no traceback
(tests/test_cli_errors.py checks the same through a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from real_scenes import REAL_DIR

from ntt.cli import eval as eval_cli
from ntt.cli import viz as viz_cli

EVAL = str(Path(sys.executable).with_name("ntt-eval"))
TINY_PROCEDURAL = [
    "data.num_train=1",
    "data.num_val=1",
    "data.num_test=1",
    "data.traffic.duration_s=8",
    "data.workers=1",
]


def _eval(tmp_path: Path, *args: str) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path / "eval"
    cmd = [EVAL, *args, f"paths.output_dir={out}", f"paths.log_dir={tmp_path / 'logs'}", "progress=false"]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300), out


def _samples(out: Path) -> int:
    return int(json.loads((out / "metrics.json").read_text())["model"]["all/n"])


def test_a_data_group_replaces_the_checkpoints_data(e2e_ckpt, tmp_path):
    """Through the console script: ``data=procedural`` + its keys, another data set than the
    checkpoint's, built in this run's ``paths.data_dir``."""
    data_dir = tmp_path / "data"
    proc, out = _eval(
        tmp_path,
        f"ckpt_path={e2e_ckpt}",
        "data=procedural",
        "data.name=other_towns",
        "data.seed_base.test=5000000",
        *TINY_PROCEDURAL,
        f"paths.data_dir={data_dir}",
        "batch_size=2",
        "num_workers=0",
        "limit_batches=1",
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert [p.name.split("-")[0] for p in data_dir.iterdir()] == ["other_towns"]  # built and read here
    assert _samples(out) == 2  # one batch of batch_size=2


@pytest.mark.skipif(not REAL_DIR.is_dir(), reason=f"no ScenarioNet scenes in {REAL_DIR}")
def test_the_real_scenarionet_scenes_by_data_group(e2e_ckpt, monkeypatch, capsys, tmp_path):
    data_dir, out = tmp_path / "data", tmp_path / "eval"
    args = [f"ckpt_path={e2e_ckpt}", "data=scenarionet", f"data.dir={REAL_DIR}", "data.workers=1"]
    args += [f"paths.data_dir={data_dir}", f"paths.output_dir={out}", "batch_size=4", "num_workers=0"]
    assert _main(eval_cli, "ntt-eval", monkeypatch, capsys, tmp_path, *args, "limit_batches=2") is None
    assert [p.name.split("-")[0] for p in data_dir.iterdir()] == ["scenarionet"]
    assert _samples(out) == 8


@pytest.mark.skipif(not REAL_DIR.is_dir(), reason=f"no ScenarioNet scenes in {REAL_DIR}")
def test_ntt_viz_draws_the_real_scenes_by_data_group(e2e_ckpt, monkeypatch, capsys, tmp_path):
    data_dir, out = tmp_path / "data", tmp_path / "viz"
    args = [f"ckpt_path={e2e_ckpt}", "compare_planner=const_vel", "data=scenarionet", f"data.dir={REAL_DIR}"]
    args += ["data.workers=1", "+overrides.data.batch_size=4", "+overrides.data.num_workers=0"]
    args += [f"paths.data_dir={data_dir}", f"out_dir={out}", "max_batches=1", "num_samples=1", "worst_k=1"]
    assert _main(viz_cli, "ntt-viz", monkeypatch, capsys, tmp_path, *args) is None
    assert [p.name.split("-")[0] for p in data_dir.iterdir()] == ["scenarionet"]  # not the checkpoint's data
    scored = (out / "scores.csv").read_text().splitlines()
    assert len(scored) == 1 + 4 and len(list(out.glob("sample_*.png"))) == 1  # header + one batch of 4


def test_a_file_that_is_not_a_checkpoint_ends_in_one_line(monkeypatch, capsys, tmp_path):
    bad = tmp_path / "notes.ckpt"
    bad.write_text("hello world\n")  # torch.load raises a KeyError on this one
    message = _main(eval_cli, "ntt-eval", monkeypatch, capsys, tmp_path, f"ckpt_path={bad}")
    assert message.startswith(
        f"ntt-eval: error: not a readable checkpoint (truncated or not a torch file): {bad}"
    )


def _main(module, tool: str, monkeypatch, capsys, tmp_path: Path, *args: str) -> str | None:
    """Run the CLI ``module.main`` in-process as ``tool`` on the command line ``args`` (Hydra parses
    it as for the console script); the one error line it ends with (None: it returned)."""
    argv = [tool, *args, f"paths.log_dir={tmp_path / 'logs'}", f"hydra.run.dir={tmp_path / 'run'}"]
    monkeypatch.setattr(sys, "argv", argv)
    capsys.readouterr()
    try:
        module.main()
    except SystemExit as stop:
        assert stop.code == 1
        err = capsys.readouterr().err
        assert "Traceback" not in err
        lines = [line for line in err.splitlines() if line.startswith(f"{tool}: error: ")]
        assert len(lines) == 1, err
        return lines[0]
    return None


def test_a_perception_checkpoint_without_a_planner_choice(perception_ckpt, monkeypatch, capsys, tmp_path):
    run = (eval_cli, "ntt-eval", monkeypatch, capsys, tmp_path, f"ckpt_path={perception_ckpt}")
    message = _main(*run)
    assert message.startswith(f"ntt-eval: error: {perception_ckpt}: stage perception did not train")
    assert "planner=const_vel" in message and "allow_untrained_planner=true" in message
    assert "planner=ntt has learnt weights" in _main(*run, "planner=ntt")


def test_ntt_viz_names_a_compare_ckpt_that_is_not_a_checkpoint(e2e_ckpt, monkeypatch, capsys, tmp_path):
    run = (viz_cli, "ntt-viz", monkeypatch, capsys, tmp_path, f"ckpt_path={e2e_ckpt}")
    message = _main(*run, f"compare_ckpt={tmp_path}")
    assert message == f"ntt-viz: error: not a checkpoint file: {tmp_path} is a directory"


def test_a_data_group_of_another_path_length_is_refused(e2e_ckpt, monkeypatch, capsys, tmp_path):
    run = (eval_cli, "ntt-eval", monkeypatch, capsys, tmp_path, f"ckpt_path={e2e_ckpt}", "data=procedural")
    message = _main(*run, "data.sample.nav.num_points=7", f"paths.data_dir={tmp_path / 'data'}")
    assert "gives m=7 navigation points" in message and "nav_points=10" in message
    assert not (tmp_path / "data").exists()  # refused before any data is built
