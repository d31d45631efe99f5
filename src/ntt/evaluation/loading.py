"""Loading a trained checkpoint for evaluation, optionally with another planner or data set.

``load_module(ckpt)`` rebuilds the NTTLitModule from the config saved in the checkpoint (its only
hyperparameter) and loads the weights strictly. The saved config is data, not a program: before
anything is instantiated every ``_target_`` in it must name a class of the ``ntt`` package
(:func:`ntt.lit.trusted_config.check_saved_config`).

``planner=<name>`` swaps the planner for the one of ``conf/model/planner/<name>.yaml`` (e.g. the
rule-based ``const_vel`` / ``nav_follow`` planners on a perception checkpoint): the planner's
weights are then taken from the checkpoint only where they exist with the same shape (none for a
rule-based planner), every other weight loads strictly. A planner with learnt parameters is
evaluated only when they are trained ones: the checkpoint's stage trained its planner
(:func:`planner_trained`), of the same class, and every planner parameter was in the checkpoint.
Otherwise ``load_module`` refuses, unless ``allow_untrained_planner`` (its initial weights then).

``data=<config>`` (a composed ``conf/data`` group) replaces the checkpoint's data config: the
model is evaluated on another data set (its navigation path length must be the model's).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf, open_dict

from ntt.lit.checkpoint import CheckpointError, read_checkpoint
from ntt.lit.config import PLANNER_GROUPS, adapt_to_planner, data_nav_points
from ntt.lit.module import NTTLitModule
from ntt.lit.trusted_config import check_saved_config
from ntt.paths import conf_dir

log = logging.getLogger(__name__)
PLANNER_PREFIX = "model.planner."
RULE_BASED_HINT = "planner=const_vel or planner=nav_follow"


def planner_config(name: str) -> DictConfig:
    """The composed ``conf/model/planner/<name>.yaml`` (ValueError naming the choices if unknown)."""
    choices = sorted(p.stem for p in (conf_dir() / "model" / "planner").glob("*.yaml"))
    if name not in choices:
        raise ValueError(f"unknown planner {name!r}; choose one of {choices}")
    return compose_train([f"model/planner={name}"]).model.planner


def compose_train(overrides: list[str]) -> DictConfig:
    """``conf/train.yaml`` composed with ``overrides``, inside a ``@hydra.main`` app (ntt-eval,
    ntt-sim, ntt-viz: its conf/) or outside one."""
    if GlobalHydra.instance().is_initialized():
        return compose("train", overrides=overrides)
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("train", overrides=overrides)


def saved_config(ckpt: Mapping[str, Any], path: str | Path) -> DictConfig:
    """The run config saved in checkpoint ``ckpt`` (read from ``path``), checked to name only
    classes of the ``ntt`` package (UntrustedConfigError otherwise)."""
    hparams = ckpt.get("hyper_parameters")
    saved = hparams.get("config") if isinstance(hparams, Mapping) else None
    if not saved or not isinstance(saved, Mapping):
        raise CheckpointError(f"{path}: no saved config in the checkpoint (not written by ntt-train?)")
    check_saved_config(saved, str(path))
    try:
        return OmegaConf.create(dict(saved))
    except Exception as err:  # noqa: BLE001  (OmegaConf's errors for values it cannot hold)
        raise CheckpointError(f"{path}: the saved config is not a config ({type(err).__name__})") from err


def planner_trained(cfg: DictConfig) -> bool:
    """Whether the run of ``cfg`` trained its planner: the stage ran it with a target or plan
    loss weight > 0 (a perception checkpoint holds the planner's initial weights only)."""
    weights = cfg.stage.get("weights") or {}
    ran = bool(cfg.stage.get("run_planner"))
    return ran and any(float(weights.get(g) or 0.0) > 0 for g in PLANNER_GROUPS)


def untrained_reason(
    cfg: DictConfig, trained: bool, saved_planner: str | None, missing: list[str]
) -> str | None:
    """Why the swapped-in planner of ``cfg`` would not run with trained weights (None: it would):
    the checkpoint did not train a planner, trained another class, or lacks some of its
    ``missing`` parameters."""
    if not trained:
        return f"its stage {cfg.stage.get('name')} did not train a planner"
    if saved_planner != cfg.model.planner._target_:
        return f"its planner is {saved_planner}, not {cfg.model.planner._target_}"
    if missing:
        return f"it lacks {len(missing)} of the planner's weights, e.g. {missing[0]} (another config?)"
    return None


def load_module(
    ckpt_path: str | Path,
    planner: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    data: Mapping[str, Any] | None = None,
    allow_untrained_planner: bool = False,
) -> tuple[NTTLitModule, DictConfig]:
    """(module in eval mode, its run config) from checkpoint ``ckpt_path``.

    Args:
        ckpt_path: a checkpoint written by ``ntt-train``.
        planner: None keeps the trained planner; a name from ``conf/model/planner`` replaces it
            (and turns the planner on, for a perception checkpoint).
        overrides: keys merged over the saved config (e.g. ``{"data": {"batch_size": 8}}``),
            after ``data``.
        data: a data config (resolved ``conf/data`` group) replacing the checkpoint's.
        allow_untrained_planner: evaluate a learnt planner whose weights were not trained (the
            checkpoint's own planner of a perception checkpoint, or a swapped-in one that the
            checkpoint has no trained weights for) instead of refusing it.
    """
    ckpt = read_checkpoint(ckpt_path)
    cfg = saved_config(ckpt, ckpt_path)
    trained = planner_trained(cfg)
    saved_planner = OmegaConf.select(cfg, "model.planner._target_")
    with open_dict(cfg):
        if data is not None:
            cfg.data = OmegaConf.create(dict(data))
        if overrides:
            cfg.merge_with(OmegaConf.create(dict(overrides)))
    if data is not None and data_nav_points(cfg.data) != int(cfg.nav_points):
        raise ValueError(
            f"data: the data set gives m={data_nav_points(cfg.data)} navigation points but the model of "
            f"{ckpt_path} is built for nav_points={cfg.nav_points} (set data.sample.nav.num_points)"
        )
    if planner is None and not trained:
        if saved_planner is None or not allow_untrained_planner:
            raise CheckpointError(
                f"{ckpt_path}: stage {cfg.stage.get('name')} did not train a planner (a perception "
                f"checkpoint); evaluate it with a rule-based planner ({RULE_BASED_HINT}), or pass "
                "allow_untrained_planner=true to run its untrained planner"
            )
        log.warning("%s: evaluating its untrained planner (allow_untrained_planner)", ckpt_path)
    with open_dict(cfg):
        if planner is not None:
            width = cfg.model.planner.get("dim") if cfg.model.get("planner") is not None else None
            cfg.model.planner = planner_config(planner)
            if width is not None and "dim" in cfg.model.planner:
                cfg.model.planner.dim = width
        cfg.stage.run_planner = True
    if planner is not None:
        adapt_to_planner(cfg)  # e.g. no L_target for a planner without a target module
    module = NTTLitModule.from_config(cfg)
    state = ckpt["state_dict"]
    if planner is None:
        module.load_state_dict(state, strict=True)
        return module.eval(), cfg
    own = module.state_dict()
    kept = {k: v for k, v in state.items() if not k.startswith(PLANNER_PREFIX)}
    planner_state = {k: v for k, v in state.items() if k.startswith(PLANNER_PREFIX) and k in own}
    kept.update({k: v for k, v in planner_state.items() if own[k].shape == v.shape})
    missing = [k for k in own if k not in kept]
    if any(not k.startswith(PLANNER_PREFIX) for k in missing):
        raise CheckpointError(f"{ckpt_path}: checkpoint lacks non-planner weights {missing[:5]}")
    params = [PLANNER_PREFIX + n for n, _ in module.model.planner.named_parameters()]
    why = untrained_reason(cfg, trained, saved_planner, [k for k in params if k not in kept])
    if params and why is not None:
        if not allow_untrained_planner:
            raise CheckpointError(
                f"{ckpt_path}: planner={planner} has learnt weights, but the checkpoint holds no trained "
                f"ones for it ({why}); evaluate a rule-based planner ({RULE_BASED_HINT}), or pass "
                "allow_untrained_planner=true to run it untrained"
            )
        log.warning("%s: planner=%s runs untrained (%s; allow_untrained_planner)", ckpt_path, planner, why)
    module.load_state_dict(kept, strict=False)
    return module.eval(), cfg
