"""Loading a trained checkpoint for evaluation, optionally with another planner.

``load_module(ckpt)`` rebuilds the NTTLitModule from the config saved in the checkpoint (its only
hyperparameter) and loads the weights strictly. ``planner=<name>`` swaps the planner for the one
of ``conf/model/planner/<name>.yaml`` (e.g. evaluate the rule-based ``const_vel`` / ``nav_follow``
planners on a perception checkpoint): the planner's weights are then taken from the checkpoint
only where they exist (none for a rule-based planner), every other weight loads strictly.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, OmegaConf, open_dict

from ntt.lit.checkpoint import read_checkpoint
from ntt.lit.config import adapt_to_planner
from ntt.lit.module import NTTLitModule
from ntt.paths import conf_dir

PLANNER_PREFIX = "model.planner."


def planner_config(name: str) -> DictConfig:
    """The composed ``conf/model/planner/<name>.yaml`` (ValueError naming the choices if unknown)."""
    choices = sorted(p.stem for p in (conf_dir() / "model" / "planner").glob("*.yaml"))
    if name not in choices:
        raise ValueError(f"unknown planner {name!r}; choose one of {choices}")
    if GlobalHydra.instance().is_initialized():  # inside a @hydra.main app (ntt-eval, ntt-viz): its conf/
        cfg = compose("train", overrides=[f"model/planner={name}"])
    else:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            cfg = compose("train", overrides=[f"model/planner={name}"])
    return cfg.model.planner


def saved_config(ckpt: Mapping[str, Any], path: str | Path) -> DictConfig:
    """The run config saved in checkpoint ``ckpt`` (read from ``path``)."""
    saved = ckpt.get("hyper_parameters", {}).get("config")
    if not saved:
        raise ValueError(f"{path}: no saved config in the checkpoint (not written by ntt-train?)")
    return OmegaConf.create(saved)


def load_module(
    ckpt_path: str | Path, planner: str | None = None, overrides: Mapping[str, Any] | None = None
) -> tuple[NTTLitModule, DictConfig]:
    """(module in eval mode, its run config) from checkpoint ``ckpt_path``.

    Args:
        ckpt_path: a checkpoint written by ``ntt-train``.
        planner: None keeps the trained planner; a name from ``conf/model/planner`` replaces it
            (and turns the planner on, for a perception checkpoint).
        overrides: keys merged over the saved config (e.g. ``{"data": {"batch_size": 8}}``).
    """
    ckpt = read_checkpoint(ckpt_path)
    cfg = saved_config(ckpt, ckpt_path)
    if overrides:
        cfg = OmegaConf.merge(cfg, OmegaConf.create(dict(overrides)))
    state = ckpt["state_dict"]
    if planner is not None:
        width = cfg.model.planner.get("dim")
        with open_dict(cfg):
            cfg.model.planner = planner_config(planner)
            if width is not None and "dim" in cfg.model.planner:
                cfg.model.planner.dim = width
            cfg.stage.run_planner = True
        adapt_to_planner(cfg)  # e.g. no L_target for a planner without a target module
    module = NTTLitModule.from_config(cfg)
    if planner is not None:
        own = module.state_dict()
        kept = {k: v for k, v in state.items() if not k.startswith(PLANNER_PREFIX)}
        kept.update({k: v for k, v in state.items() if k.startswith(PLANNER_PREFIX) and k in own})
        missing = [k for k in own if k not in kept]
        if any(not k.startswith(PLANNER_PREFIX) for k in missing):
            raise ValueError(f"{ckpt_path}: checkpoint lacks non-planner weights {missing[:5]}")
        module.load_state_dict(kept, strict=False)
    else:
        module.load_state_dict(state, strict=True)
    return module.eval(), cfg
