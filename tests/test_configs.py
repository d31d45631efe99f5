"""The Hydra tree: every experiment / group option composes and resolves, every yaml key is
commented, and bad values stop before training with a clear message."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from fake_batch import fake_batch
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException
from omegaconf import OmegaConf

from ntt.lit.config import check_config, conf_dir, plain
from ntt.metrics.suite import EvalSuite
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

CONF = conf_dir()
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
KEY = re.compile(r"^\s*(- )?[\w/@.\-]+:(\s|$)")
# the training tree (conf/data and the model sub-groups belong to the data / model code)
TRAINING_TREE = ("train.yaml", "eval.yaml", "model/default.yaml", "stage", "loss", "trainer", "logger")
TRAINING_TREE += ("callbacks", "paths", "experiment", "debug", "hydra", "budget", "suite", "model/paper.yaml")
TRAINING_TREE += ("hparams_search", "simulate.yaml", "sim")
WIDE_PLANNERS = ("ntt", "no_target", "target_emb", "target_cmd", "vad")  # the planners with a token width


def compose_train(*overrides: str, tmp: Path | None = None):
    base = [f"paths.output_dir={tmp or '/tmp/ntt-run'}"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="train", overrides=[*base, *overrides])


def test_conf_dir_found_from_the_package():
    assert (CONF / "train.yaml").is_file() and (CONF / "eval.yaml").is_file()


def test_paper_tables_have_experiments():
    expected = {"quickstart", "perception", "table1_ntt", "table1_vad", "table2_no_target"}
    expected |= {"table3_target_emb", "table3_target_cmd"}
    assert expected <= set(EXPERIMENTS)


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_composes_and_resolves(experiment):
    cfg = compose_train(f"experiment={experiment}")
    values = plain(cfg)  # every interpolation resolves
    assert values["name"] == experiment
    assert values["model"]["_target_"] == "ntt.model.ntt_model.NTTModel"
    assert values["stage"]["name"] in ("perception", "e2e")
    if values["stage"]["name"] == "perception":
        assert values["stage"]["weights"] == {"map": 1.0, "agent": 0.25, "target": 0.0, "plan": 0.0}
        assert not values["stage"]["run_planner"]
    else:
        assert values["stage"]["weights"]["plan"] == 1.0 and values["stage"]["run_planner"]


@pytest.mark.parametrize("budget", sorted(p.stem for p in (CONF / "budget").glob("*.yaml")))
@pytest.mark.parametrize("experiment", ["perception", "table1_ntt"])
def test_every_budget_sets_each_stage_its_own_epochs(budget, experiment):
    cfg = plain(compose_train(f"experiment={experiment}", f"budget={budget}"))
    assert cfg["trainer"]["max_epochs"] == cfg["budget_epochs"][cfg["stage"]["name"]]
    assert cfg["name"] == experiment  # a budget changes the size of a run, not which paper row it is


GROUPS = ["model", "model/planner", "stage", "trainer", "logger", "debug", "data", "model/encoder", "suite"]


@pytest.mark.parametrize("group", GROUPS)
def test_every_group_option_composes(group):
    for option in sorted(p.stem for p in (CONF / group).glob("*.yaml")):
        cfg = compose_train(f"{group}={option}")
        plain(cfg)


def test_stage_weights_and_plan_term_weights_match_the_paper():
    cfg = compose_train("stage=e2e")
    assert dict(cfg.stage.weights) == {"map": 1.0, "agent": 0.25, "target": 0.2, "plan": 1.0}
    plan = {k: v.weight for k, v in cfg.loss.plan.items()}
    assert plan == {"collision": 1.0, "boundary": 1.0, "direction": 0.5, "regression": 1.0}
    assert cfg.optim.lr == 1e-4 and cfg.optim.weight_decay == 0.01
    assert cfg.callbacks.model_checkpoint.save_last
    assert cfg.callbacks.model_checkpoint.monitor == "val/all/l2_stp3_avg"
    assert compose_train("stage=perception").callbacks.model_checkpoint.monitor == "val/loss"


@pytest.mark.parametrize("planner", WIDE_PLANNERS)
def test_model_dim_is_the_one_width_of_every_part(planner):
    """Changing ``model.dim`` changes every part's width (no second value to keep equal)."""
    cfg = compose_train(f"model/planner={planner}", "model.dim=48")
    parts = ("encoder", "map_decoder", "agent_decoder", "planner")
    assert [cfg.model[p].dim for p in parts] == [48] * 4
    paper = compose_train(f"model/planner={planner}", "model=paper")  # the paper-size preset
    assert [paper.model[p].dim for p in parts] == [256] * 4
    assert paper.model.map_decoder.num_queries == 100 and paper.model.agent_decoder.num_queries == 300


def test_nav_points_follow_the_data():
    cfg = compose_train("data.sample.nav.num_points=7")
    assert cfg.nav_points == 7
    check_config(cfg)  # model and data agree without a second override


def test_one_suite_config_for_validation_and_ntt_eval():
    """Training validation (suite/val) is the full suite of ntt-eval (suite/full) with fewer
    subsets and metrics: the same ego box, from one file, equal to the vocabulary's."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        full = compose(config_name="eval", overrides=["ckpt_path=x.ckpt"]).suite
        changed = compose(config_name="eval", overrides=["ckpt_path=x.ckpt", "suite=val"]).suite
    val = compose_train().suite
    assert OmegaConf.to_container(val) == OmegaConf.to_container(changed)
    assert (val.ego_length, val.ego_width) == (full.ego_length, full.ego_width) == (EGO_LENGTH, EGO_WIDTH)
    assert set(val.subsets) < set(full.subsets) and set(val.collision_modes) <= set(full.collision_modes)


def test_e2e_monitor_is_a_key_the_validation_suite_logs():
    suite = EvalSuite(**OmegaConf.to_container(compose_train().suite))
    batch = fake_batch(B=2)
    suite.update({"plan": batch["ego_future"][..., :2]}, batch)
    logged = {f"val/{k}" for k in suite.compute()}
    assert compose_train("stage=e2e").stage.monitor in logged and "val/turning/col_box_avg" in logged


def test_run_dir_is_deterministic_not_a_timestamp():
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(
            config_name="train", overrides=["experiment=quickstart", "seed=3"], return_hydra_config=True
        )
    assert cfg.hydra.run.dir == f"{cfg.paths.log_dir}/train/quickstart_seed3"  # same every time
    assert OmegaConf.to_container(cfg, resolve=False)["run_name"] == "${name}_seed${seed}"


def test_every_yaml_key_is_commented():
    bad = []
    for path in sorted(CONF.rglob("*.yaml")):
        rel = str(path.relative_to(CONF))
        if not any(rel == t or rel.startswith(t + "/") for t in TRAINING_TREE):
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if KEY.match(line) and "#" not in line:
                bad.append(f"{path.relative_to(CONF)}:{n}: {line.strip()}")
    assert not bad, "uncommented keys:\n" + "\n".join(bad)


def test_the_sim_group_sets_every_field_of_sim_config_to_its_default():
    import dataclasses

    from ntt.sim.config import SimConfig

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        overrides = ["planner=const_vel", "paths.output_dir=/tmp/ntt-sim"]
        cfg = compose(config_name="simulate", overrides=overrides)
    values = plain(cfg)
    assert values["sim"] == dataclasses.asdict(SimConfig())
    assert values["run_name"] == "sim_reactive_seed0"


# ---------------------------------------------------------------- bad configs


def test_unknown_planner_is_a_clear_hydra_error():
    with pytest.raises(HydraException, match="nope"):
        compose_train("model/planner=nope")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("stage.weights.plan=-1.0", "must be >= 0"),
        ("nav_points=8", "navigation path length mismatch"),
        ("init_from=/does/not/exist.ckpt", "init_from: checkpoint not found"),
        ("stage=perception stage.weights.plan=1.0", "run_planner is false"),
    ],
)
def test_bad_values_stop_before_training(override, message):
    cfg = compose_train(*override.split())
    with pytest.raises(ValueError, match=message):
        check_config(cfg)


def test_good_config_passes_the_checks():
    for experiment in ("quickstart", "perception"):
        check_config(compose_train(f"experiment={experiment}"))
