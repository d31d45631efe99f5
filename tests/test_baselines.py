"""The constant-velocity reference plan: hand-worked cases, its use of the past only, and its
report beside the planner's metrics (validation logs, ``ntt-eval``'s side-by-side table)."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
import torch
from fake_batch import fake_batch
from hydra import compose, initialize_config_dir
from lightning.pytorch import Trainer
from tiny_run import TINY_DATA, TINY_MODEL
from torch.utils.data import DataLoader

from ntt.cli.eval import evaluate
from ntt.lit.config import conf_dir
from ntt.lit.module import NTTLitModule
from ntt.planning import constant_velocity_plan

CONF = str(conf_dir())
QUICKSTART = Path(__file__).resolve().parents[1] / "scripts" / "quickstart.sh"


def _history(last_step: tuple[float, float], earlier: float = 0.0) -> torch.Tensor:
    """(1, 4, 3) history whose last displacement (t0 - 0.5 s -> t0) is ``last_step``; the earlier
    rows are arbitrary (``earlier``) and must not matter."""
    h = torch.full((1, 4, 3), earlier)
    h[0, 2, :2] = -torch.tensor(last_step)
    h[0, 3] = 0.0  # the ego at t0 is the origin
    return h


def test_const_vel_hand_worked():
    # last displacement (2, 0.5) m in 0.5 s: v = (4, 1) m/s; waypoint k at k * 0.5 s
    plan = constant_velocity_plan(_history((2.0, 0.5)))
    expected = torch.tensor([[2.0 * k, 0.5 * k] for k in range(1, 7)])
    assert plan.shape == (1, 6, 2)
    assert torch.allclose(plan[0], expected)
    # another horizon / spacing: 3 waypoints 0.25 s apart -> (1, 0.25), (2, 0.5), (3, 0.75)
    plan = constant_velocity_plan(_history((2.0, 0.5)), num_steps=3, dt=0.25)
    assert torch.allclose(plan[0], torch.tensor([[1.0, 0.25], [2.0, 0.5], [3.0, 0.75]]))


def test_const_vel_reads_only_the_last_displacement():
    a = constant_velocity_plan(_history((3.0, -1.0), earlier=0.0))
    b = constant_velocity_plan(_history((3.0, -1.0), earlier=-7.5))  # another older past
    assert torch.equal(a, b)
    standing = constant_velocity_plan(torch.zeros(2, 4, 3))
    assert torch.equal(standing, torch.zeros(2, 6, 2))


def test_const_vel_bad_arguments():
    with pytest.raises(ValueError, match="ego_history must be"):
        constant_velocity_plan(torch.zeros(2, 3, 3))
    with pytest.raises(ValueError, match="num_steps >= 1 and dt > 0"):
        constant_velocity_plan(torch.zeros(2, 4, 3), dt=0.0)


def _module(tmp_path) -> NTTLitModule:
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(
            config_name="train",
            overrides=[
                f"paths.data_dir={tmp_path / 'data'}",
                f"paths.log_dir={tmp_path}",
                f"paths.output_dir={tmp_path}",
                *TINY_DATA,
                *TINY_MODEL,
            ],
        )
    return NTTLitModule.from_config(cfg)


def test_validation_reports_const_vel_with_the_same_metric(tmp_path):
    batch = fake_batch(B=3, seed=4)  # the GT ego drives straight at constant speed
    speed = batch["ego_status"][:, 0]
    batch["ego_history"][:, 2, :2] = torch.stack([-0.5 * speed, torch.full_like(speed, -0.5)], -1)
    # const-vel then drifts 0.5 m left per step: error 0.5 k at step k = 1..6
    trainer = Trainer(accelerator="cpu", logger=False, enable_progress_bar=False, enable_model_summary=False)
    out = trainer.validate(
        _module(tmp_path), dataloaders=DataLoader([batch], batch_size=None), verbose=False
    )[0]
    assert out["val/const_vel/all/l2_stp3_1s"] == pytest.approx(0.75)  # mean(0.5, 1.0)
    assert out["val/const_vel/all/l2_stp3_2s"] == pytest.approx(1.25)  # mean(0.5 .. 2.0)
    assert out["val/const_vel/all/l2_stp3_3s"] == pytest.approx(1.75)  # mean(0.5 .. 3.0)
    assert out["val/const_vel/all/l2_stp3_avg"] == pytest.approx(1.25)
    assert {"val/const_vel/all/col_box_avg", "val/const_vel/turning/l2_stp3_avg"} <= set(out)
    assert out["val/all/l2_stp3_avg"] != pytest.approx(out["val/const_vel/all/l2_stp3_avg"])  # the planner


def test_eval_prints_planner_and_const_vel_rows(tmp_path, capsys):
    module = _module(tmp_path)
    ckpt = tmp_path / "untrained.ckpt"
    torch.save(
        {"state_dict": module.state_dict(), "hyper_parameters": {"config": module.hparams["config"]}}, ckpt
    )
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        ecfg = compose(
            config_name="eval",
            overrides=[
                f"ckpt_path={ckpt}",
                f"paths.log_dir={tmp_path}",
                f"paths.output_dir={tmp_path / 'eval'}",
                "progress=false",
            ],
        )
    metrics = evaluate(ecfg)
    printed = capsys.readouterr().out
    rows: dict[str, str] = {}
    for line in printed.split("all:", 1)[1].splitlines():  # the all-samples table comes first
        if line.startswith("| "):
            rows.setdefault(line.split("|")[1].strip(), line)
    # comparison.md: one row per plan, cells "L2 1s | 2s | 3s | avg | ..." to 3 digits, same samples
    assert rows["NTTPlanner"].split("|")[5].strip() == f"{metrics['test/all/l2_stp3_avg']:.3f}"
    assert rows["const_vel"].split("|")[5].strip() == f"{metrics['test/const_vel/all/l2_stp3_avg']:.3f}"
    assert metrics["test/all/n"] == metrics["test/const_vel/all/n"] > 0
    assert (tmp_path / "eval" / "comparison.md").read_text() in printed


def test_quickstart_script_builds_the_data_set_the_experiments_train_on(tmp_path):
    """scripts/quickstart.sh's ntt-data overrides give the same cache folder and split contents
    as the data config of both quickstart experiments (else stage 1 would rebuild the data)."""
    from ntt.data.splits import SPLITS, dataset_dir, plain_config, split_plan

    line = next(li for li in QUICKSTART.read_text().splitlines() if li.startswith("DATA_OVERRIDES=("))
    script = shlex.split(line.removeprefix("DATA_OVERRIDES=(").removesuffix(")"))
    paths = [f"paths.data_dir={tmp_path}", f"paths.log_dir={tmp_path}", f"paths.output_dir={tmp_path}"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        built = plain_config(compose(config_name="data", overrides=[*paths, *script]).data)
        trained = [
            plain_config(compose(config_name="train", overrides=[*paths, f"experiment={e}"]).data)
            for e in ("quickstart_perception", "quickstart")
        ]
    for cfg in trained:
        assert dataset_dir(cfg) == dataset_dir(built) and dataset_dir(cfg).name.startswith("quickstart-")
        for split in SPLITS:
            assert split_plan(cfg, split).identity == split_plan(built, split).identity
