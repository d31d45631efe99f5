"""The run config: the checks that stop a bad config before any training starts (``conf_dir`` and
the ``ntt_repo_root`` resolver live in :mod:`ntt.paths`)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf, open_dict

from ntt.data.splits import sample_config
from ntt.lit.objective import check_weights
from ntt.lit.optimized_metric import check_optimized_metric
from ntt.paths import conf_dir  # noqa: F401  (re-exported: the CLIs and tests import it from here)

log = logging.getLogger(__name__)
PLANNER_GROUPS = ("target", "plan")


def plain(cfg: DictConfig) -> dict[str, Any]:
    """The resolved config as plain dicts / lists / scalars (safe for ``weights_only`` loading)."""
    return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)


def data_nav_points(data_cfg: DictConfig) -> int:
    """m of the data config: the effective ``sample.nav.num_points`` (dataclass default where the
    yaml leaves it out). ``data_cfg`` is the datamodule config; its data-set section is its
    ``data`` argument when it has one."""
    section = data_cfg.get("data", data_cfg) if isinstance(data_cfg.get("data"), DictConfig) else data_cfg
    return int(sample_config(OmegaConf.to_container(section, resolve=True)).nav.num_points)


def check_config(cfg: DictConfig) -> None:
    """ValueError with a plain message for a config that must not start training: a negative or
    missing stage weight, a planner loss while the planner is off, a navigation-path length m that
    differs between model and data, training a planner without learnt parameters, a missing
    ``init_from`` checkpoint, an ``optimized_metric`` that is not a validation metric."""
    weights = check_weights(cfg.stage.weights, f"stage={cfg.stage.name}: stage.weights")
    if not cfg.stage.run_planner and any(weights.get(g, 0.0) > 0 for g in PLANNER_GROUPS):
        raise ValueError(
            f"stage={cfg.stage.name}: run_planner is false but the target / plan weights are "
            f"{[weights.get(g) for g in PLANNER_GROUPS]}; set them to 0 or run the planner"
        )
    m_data = data_nav_points(cfg.data)
    if int(cfg.nav_points) != int(m_data):
        raise ValueError(
            f"navigation path length mismatch: the model is configured for nav_points={cfg.nav_points} "
            f"but the data gives m={m_data} (data.sample.nav.num_points); make them equal"
        )
    check_planner_trainable(cfg, weights)
    if cfg.init_from is not None and not Path(str(cfg.init_from)).is_file():
        raise ValueError(
            f"init_from: checkpoint not found: {cfg.init_from} (train stage 1 first, e.g. "
            "`ntt-train experiment=perception`, or pass init_from=null to start from scratch)"
        )
    if cfg.get("optimized_metric") is not None:
        monitor = OmegaConf.select(cfg, "callbacks.model_checkpoint.monitor")
        check_optimized_metric(str(cfg.optimized_metric), monitor)


def check_planner_trainable(cfg: DictConfig, weights: dict[str, float]) -> None:
    """ValueError when ``cfg.train`` would train, with planner losses on, a planner that has no
    learnt parameters (the rule-based ``const_vel`` / ``nav_follow``): its losses could move
    nothing of the planner. Such a planner is evaluated, not trained (``train=false``, or
    :func:`ntt.evaluation.loading.load_module` with ``planner=<name>`` on a checkpoint)."""
    planner_cfg = OmegaConf.select(cfg, "model.planner")
    if not (cfg.get("train", True) and cfg.stage.run_planner and planner_cfg is not None):
        return
    if not any(weights.get(g, 0.0) > 0 for g in PLANNER_GROUPS):
        return
    planner = instantiate(planner_cfg, _convert_="all")
    if next(planner.parameters(), None) is None:
        raise ValueError(
            f"model.planner {type(planner).__name__} has no learnt parameters: training it with the "
            f"target / plan weights {[weights.get(g) for g in PLANNER_GROUPS]} > 0 trains nothing of "
            "the planner. Evaluate it instead (train=false, or "
            "ntt.evaluation.loading.load_module(<ckpt>, planner=<name>)), or set the target / plan "
            "weights to 0"
        )


def adapt_to_planner(cfg: DictConfig) -> None:
    """L_target applies only to planners with a target module (``TargetPlanner`` subclasses):
    for another planner (no_target, vad) a target weight > 0 is set to 0 *in the config*, with a
    warning, so that ``-m model/planner=ntt,no_target,vad`` sweeps work and the saved config says
    what was trained."""
    from ntt.model.planner import TargetPlanner

    target = OmegaConf.select(cfg, "model.planner._target_")
    if target is None or issubclass(get_class(target), TargetPlanner):
        return
    if cfg.stage.weights.get("target", 0.0) > 0:
        log.warning("planner %s has no target module: stage.weights.target set to 0", target)
        with open_dict(cfg):
            cfg.stage.weights.target = 0.0
