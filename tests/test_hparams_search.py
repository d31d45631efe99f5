"""The Optuna hyper-parameter searches (conf/hparams_search) and the value a run returns to them
(``optimized_metric``, ntt.lit.optimized_metric): every search composes over the quickstart, every
value of its search space is one the composed config takes, its objective is a key the run logs;
a tiny 2-trial search runs end to end through the real CLI (its mistakes: tests/test_cli_errors.py)."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from fake_batch import fake_batch
from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf
from tiny_run import tiny

from ntt.lit.config import check_config, conf_dir
from ntt.lit.optimized_metric import (
    OptimizedMetricCheck,
    best_metrics,
    check_optimized_metric,
    optimized_value,
)
from ntt.metrics.suite import EvalSuite

CONF = conf_dir()
SEARCHES = sorted(p.stem for p in (CONF / "hparams_search").glob("*.yaml"))
EXPERIMENT = {"target": "quickstart", "perception": "quickstart_perception"}  # what each search tunes
NTT_TRAIN = str(Path(sys.executable).with_name("ntt-train"))


def compose_search(search: str, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(
            config_name="train",
            overrides=["paths.output_dir=/tmp/ntt-run", f"hparams_search={search}", *overrides],
            return_hydra_config=True,
        )


def trial_values(key: str, spec: str) -> list:
    """The values a trial can give ``key`` under the sweeper's ``spec``: every choice, or both
    ends of an interval (parsed by Hydra's override grammar, as the sweeper parses it)."""
    override = OverridesParser.create().parse_override(f"{key}={spec}")
    if override.is_choice_sweep():
        return list(override.sweep_iterator())
    assert override.is_interval_sweep(), f"{key}: {spec} is neither a choice nor an interval"
    return [override.value().start, override.value().end]


def test_every_search_has_its_experiment():
    assert sorted(EXPERIMENT) == SEARCHES and "target" in SEARCHES


@pytest.mark.parametrize("search", SEARCHES)
def test_every_search_composes_with_the_quickstart_into_its_own_sweep_dir(search):
    cfg = compose_search(search, "experiment=quickstart")
    sweeper = cfg.hydra.sweeper
    assert sweeper._target_ == "hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper"
    assert sweeper.direction == "minimize" and sweeper.n_trials >= 2 and sweeper.n_jobs == 1
    assert sweeper.sampler._target_ == "optuna.samplers.TPESampler" and sweeper.sampler.seed is not None
    assert cfg.hydra.mode.name == "MULTIRUN" and cfg.optimized_metric.startswith("val/")
    # not the plain multirun's folder of the experiment, not another search's
    assert cfg.hydra.sweep.dir == f"{cfg.paths.log_dir}/train/hparams_search/{search}_quickstart"
    assert OmegaConf.to_container(cfg.hydra.sweep)["subdir"] == "${hydra.job.num}"  # a folder per trial


@pytest.mark.parametrize("search", SEARCHES)
def test_every_search_space_value_is_one_the_config_takes(search):
    """Each value of each search-space entry composes (a misspelt key or option is a Hydra
    error) and lands on the key it names."""
    params = compose_search(search, f"experiment={EXPERIMENT[search]}").hydra.sweeper.params
    assert params
    for key, spec in params.items():
        for value in trial_values(key, spec):
            cfg = compose_search(search, f"experiment={EXPERIMENT[search]}", f"{key}={value}")
            if "/" in key:  # a config group: the option chosen
                assert cfg.hydra.runtime.choices[key] == value, key
            else:
                assert OmegaConf.select(cfg, key) == pytest.approx(value), key


@pytest.mark.parametrize("search", SEARCHES)
def test_every_search_objective_is_a_key_its_run_logs(search):
    cfg = compose_search(search, f"experiment={EXPERIMENT[search]}")
    check_config(cfg)  # a validation key; a _best only of the checkpoint's monitor
    suite = EvalSuite(**OmegaConf.to_container(cfg.suite))
    batch = fake_batch(B=2)
    gt = batch["ego_future"][..., :2]
    suite.update({"plan": gt, "target_point": gt[:, -1]}, batch)
    logged = {f"val/{k}" for k in suite.compute()} | {"val/loss"}  # the suite's keys, the total loss
    monitor = cfg.callbacks.model_checkpoint.monitor
    assert cfg.optimized_metric.removesuffix("_best") in logged and monitor in logged


def test_target_search_minimises_the_target_miss_rate_over_the_target_knobs():
    cfg = compose_search("target", "experiment=quickstart")
    assert cfg.optimized_metric == "val/all/target_miss" and cfg.stage.name == "e2e"
    assert set(cfg.hydra.sweeper.params) == {
        "stage.weights.target",
        "loss.target.target.mode",
        "model/planner/candidates",
        "model.planner.teacher_forcing",
        "optim.lr",
    }


# ---------------------------------------------------------------- optimized_metric (unit)


def test_optimized_metric_must_be_a_validation_key_and_best_only_of_the_monitor():
    check_optimized_metric("val/all/target_miss", "val/all/l2_stp3_avg")
    check_optimized_metric("val/loss_best", "val/loss")
    with pytest.raises(ValueError, match="never the training loss or the test split"):
        check_optimized_metric("test/all/l2_stp3_avg", "val/loss")
    with pytest.raises(ValueError, match=r"only the checkpoint monitor has a best value \(val/loss_best\)"):
        check_optimized_metric("val/all/target_miss_best", "val/loss")


def test_optimized_value_is_the_logged_value_or_a_one_line_error_listing_the_keys():
    metrics = {"val/all/target_miss": 25.0, "val/all/target_err": 1.5, "val/loss": 2.0, "train/loss": 3.0}
    assert optimized_value("val/all/target_miss", metrics) == 25.0
    with pytest.raises(ValueError) as err:
        optimized_value("val/all/target_mis", metrics)
    assert str(err.value) == (
        "optimized_metric=val/all/target_mis was not logged (closest: val/all/target_miss, "
        "val/all/target_err); the logged validation metrics: "
        "val/all/target_err, val/all/target_miss, val/loss"
    )
    with pytest.raises(ValueError, match="val/all/target_miss is nan: nothing was counted"):
        optimized_value("val/all/target_miss", {"val/all/target_miss": math.nan})


def test_best_metrics_is_the_checkpoint_monitors_best_score():
    ckpt = SimpleNamespace(monitor="val/loss", best_model_score=torch.tensor(1.25))
    assert best_metrics(SimpleNamespace(checkpoint_callback=ckpt)) == {"val/loss_best": 1.25}
    ckpt.best_model_score = None  # no validation yet, or checkpointing off (fast_dev_run)
    assert best_metrics(SimpleNamespace(checkpoint_callback=ckpt)) == {}
    assert best_metrics(SimpleNamespace(checkpoint_callback=None)) == {}


def test_optimized_metric_check_stops_at_a_validation_that_did_not_log_it():
    check = OptimizedMetricCheck("val/loss_best")
    check.on_validation_end(SimpleNamespace(sanity_checking=False, callback_metrics={"val/loss": 1.0}), None)
    check.on_validation_end(SimpleNamespace(sanity_checking=True, callback_metrics={}), None)  # sanity: no
    with pytest.raises(ValueError, match="optimized_metric=val/loss_best was not logged"):
        check.on_validation_end(SimpleNamespace(sanity_checking=False, callback_metrics={"val/x": 1.0}), None)


# ---------------------------------------------------------------- through the CLI


def test_tiny_target_search_runs_two_trials_and_writes_the_best(data_root, tmp_path):
    cmd = [NTT_TRAIN, "-m", "hparams_search=target", "experiment=quickstart", "hydra.sweeper.n_trials=2"]
    cmd += [*tiny(data_root, tmp_path), "callbacks.bev_pictures.num_samples=0"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    sweep = tmp_path / "train" / "hparams_search" / "target_quickstart"
    result = OmegaConf.load(sweep / "optimization_results.yaml")
    rows = list(csv.DictReader((sweep / "results.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["overrides"] != rows[1]["overrides"]  # two different trials
    values = [float(r["val/all/target_miss"]) for r in rows]  # each trial's objective, in its row
    assert all(0.0 <= v <= 100.0 for v in values)
    assert math.isfinite(result.best_value) and result.best_value == pytest.approx(min(values), abs=1e-5)
    assert set(result.best_params) == set(compose_search("target").hydra.sweeper.params)
    for job in ("0", "1"):  # one folder per trial
        assert (sweep / job / "checkpoints" / "last.ckpt").is_file()
