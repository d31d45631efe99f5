"""``ntt-sim``: drive a planner in closed loop through the held-out procedural towns.

    ntt-sim ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt sim.num_routes=50
    ntt-sim ckpt_path=... planner=nav_follow sim.traffic=log
    ntt-sim planner=const_vel                   # rule-based planners need no checkpoint
    ntt-sim planner=pdm_closed                  # the field's rule-based reference (PDM-Closed)
    ntt-sim planner=expert sim.traffic=log      # the expert's log driven through the tracker
    ntt-sim ckpt_path=... perturbation.lateral_m=5   # a wrong navigation path, one draw per route
    ntt-sim ckpt_path=... perturbation.exit_swap=true   # the path through another exit, whole drive

A checkpoint is loaded as ``ntt-eval`` loads it (:func:`ntt.evaluation.loading.load_module`: its
saved config checked, ``planner=`` swaps another learnt planner in); its data config gives the
towns and the sample builder's settings (``data=<conf/data name>`` replaces it). The rule-based
planners (``const_vel``, ``nav_follow``, ``pdm_closed``, ``expert``) run without the model; with
a checkpoint they take its data config, without one ``conf/data/procedural``. Written to this run's directory
(``logs/sim/<name>_<traffic>_seed<seed>``): ``routes.csv`` (one row per route: its seed, whether
the expert turns, every score), ``metrics.json`` (the aggregates: mean and ``_std`` over routes),
``metrics.md``, one row of ``results.csv`` / ``results.md`` per run (in the sweep directory for
``-m``: one table for the sweep), and an animated GIF of each
of the ``animate`` worst routes by CLS (then PDMS): ``worst<k>_route<i>.gif``
(:func:`ntt.sim.animation.animate_drive`).
"""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import hydra
import lightning.pytorch as pl
import numpy as np
from omegaconf import DictConfig, OmegaConf

from ntt.cli.errors import ntt_main
from ntt.cli.eval import planner_name
from ntt.data.splits import sample_config
from ntt.evaluation.loading import compose_train, load_module, planner_config, saved_config
from ntt.evaluation.tables import Column, markdown_table
from ntt.lit.checkpoint import read_checkpoint
from ntt.lit.logging import append_results, results_dir
from ntt.lit.module import NTTLitModule
from ntt.planning.nav_perturb import NavPerturbation
from ntt.sim.animation import PlanAt, animate_drive, plans_from_ego_frame
from ntt.sim.config import SimConfig
from ntt.sim.drivers import EXPERT, Driver, ExpertDriver, ModelDriver, RulePlanner
from ntt.sim.metrics import aggregate, score_drive
from ntt.sim.pdm_closed import PDMClosedDriver
from ntt.sim.routes import SimRoute, make_routes
from ntt.sim.simulator import SimOutput, simulate

log = logging.getLogger(__name__)
RULE_BASED = ("const_vel", "nav_follow", PDMClosedDriver.name, EXPERT)
MAIN = [
    Column("cls", "CLS"),
    Column("pdms", "PDMS"),
    Column("no_at_fault_collisions", "NC"),
    Column("drivable_area_compliance", "DAC"),
    Column("driving_direction_compliance", "DDC"),
    Column("making_progress", "MP"),
    Column("ego_progress", "EP"),
    Column("time_to_collision_within_bound", "TTC"),
    Column("ego_is_comfortable", "C"),
    Column("collisions_per_km", "col / km"),
    Column("route_completion", "completion"),
    Column("wrong_exit", "wrong exit"),
]


def _driver(cfg: DictConfig, routes: list[SimRoute], module: NTTLitModule | None, name: str) -> Driver:
    if cfg.planner == PDMClosedDriver.name:
        return PDMClosedDriver()
    if cfg.planner == EXPERT:
        return ExpertDriver([r.log.ego.xy for r in routes])
    if module is not None:
        return ModelDriver(module, name, cfg.device)
    return RulePlanner(hydra.utils.instantiate(planner_config(cfg.planner)), cfg.planner)


def _load(cfg: DictConfig) -> tuple[NTTLitModule | None, dict, str]:
    """(module or None, data config, planner name) of the run (see the module docstring)."""
    data = OmegaConf.to_container(cfg.data, resolve=True) if cfg.get("data") is not None else None
    if cfg.ckpt_path is None:
        if cfg.planner not in RULE_BASED:
            raise ValueError(
                f"planner={cfg.planner} needs a checkpoint (ckpt_path=); "
                f"without one choose one of {RULE_BASED}"
            )
        default = OmegaConf.to_container(compose_train(["paths.output_dir=."]).data, resolve=True)
        return None, data if data is not None else default, cfg.planner
    if cfg.planner in RULE_BASED:  # the checkpoint gives the data config only
        saved = saved_config(read_checkpoint(cfg.ckpt_path), cfg.ckpt_path).data
        return None, data if data is not None else OmegaConf.to_container(saved, resolve=True), cfg.planner
    untrained = bool(cfg.allow_untrained_planner)
    module, run_cfg = load_module(
        cfg.ckpt_path, planner=cfg.planner, data=data, allow_untrained_planner=untrained
    )
    return module, OmegaConf.to_container(run_cfg.data, resolve=True), planner_name(run_cfg, cfg.planner)


def route_plans(out: SimOutput, route: int, replan_steps: int) -> list[PlanAt]:
    """Route ``route``'s plans of the run, with the target planners' candidates and choices, as the
    global :class:`PlanAt` the animation draws."""
    made = out.plans
    plans = np.stack([p.plan[route] for p in made])
    candidates = targets = None
    if made[0].target_candidates is not None:
        candidates = [p.target_candidates[route][p.target_mask[route]] for p in made]
        targets = np.stack([p.target_point[route] for p in made])
    return plans_from_ego_frame(out.drives[route], plans, replan_steps, candidates, targets)


def animate_worst(
    out: SimOutput, rows: list[dict], sim: SimConfig, name: str, count: int, out_dir: Path
) -> list[Path]:
    """GIFs of the ``count`` routes with the lowest CLS (then PDMS), worst first."""
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["cls"], rows[i]["pdms"]))[:count]
    paths = []
    for k, i in enumerate(order):
        r = rows[i]
        title = f"{name}, route {r['route']} (seed {r['seed']}): CLS {r['cls']:.2f}, PDMS {r['pdms']:.2f}"
        path = out_dir / f"worst{k}_route{r['route']}.gif"
        paths.append(animate_drive(out.drives[i], path, route_plans(out, i, sim.replan_steps), title))
    return paths


def run(cfg: DictConfig) -> dict[str, float]:
    """Simulate, score and save; returns the aggregates."""
    sim = SimConfig(**OmegaConf.to_container(cfg.sim, resolve=True))
    pl.seed_everything(int(cfg.seed), workers=True)
    module, data_cfg, name = _load(cfg)
    routes = make_routes(data_cfg, sim)
    driver = _driver(cfg, routes, module, name)
    perturbation = NavPerturbation(**OmegaConf.to_container(cfg.perturbation))
    out = simulate(
        routes, driver, sim, sample_config(data_cfg), progress=bool(cfg.progress), perturbation=perturbation
    )
    rows = []
    for r, drive, swapped in zip(routes, out.drives, out.swapped, strict=True):
        rows.append(
            {"route": r.job.index, "seed": r.job.seed, "turns": float(r.turns), **score_drive(drive)}
            | ({"swapped": float(swapped)} if perturbation.exit_swap else {})
        )
    metrics = aggregate([{k: v for k, v in row.items() if k not in ("route", "seed")} for row in rows])
    if perturbation.exit_swap:  # the swapped routes whose drive left the route where the path did
        followed = [row["wrong_exit"] for row in rows if row["swapped"]]
        metrics["exit_swap_follow"] = float(np.mean(followed)) if followed else float("nan")
    metrics.update(
        {
            "routes": float(len(routes)),
            "simulated_s_per_wall_s": out.simulated_s / out.seconds,
            "wall_s": out.seconds,
            "planner_s": out.planner_seconds,
        }
    )
    log.info(
        "%s: %d routes x %.0f s in %.1f s (%.1f simulated s per wall s; planner %.1f s)",
        driver.name,
        len(routes),
        sim.route_s,
        out.seconds,
        metrics["simulated_s_per_wall_s"],
        out.planner_seconds,
    )
    out_dir = Path(cfg.paths.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / "routes.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=1))
    head = (
        f"# {driver.name}, closed loop: {len(routes)} routes x {sim.route_s:.0f} s of {sim.split}, "
        f"traffic {sim.traffic}, tracker {sim.tracker}, re-plan every {sim.replan_s} s, "
        f"navigation path {perturbation.name}\n\n"
    )
    table = markdown_table({driver.name: [{f"all/{k}": v for k, v in metrics.items()}]}, MAIN, digits=3)
    (out_dir / "metrics.md").write_text(head + table)
    row = {"ckpt": str(cfg.ckpt_path), "planner": driver.name, "traffic": sim.traffic, "tracker": sim.tracker}
    row["perturbation"] = perturbation.name
    row.update({k: round(v, 6) for k, v in metrics.items() if not k.endswith("_std")})
    append_results(results_dir(out_dir), row, stem="results")
    for path in animate_worst(out, rows, sim, driver.name, int(cfg.animate), out_dir):
        log.info("wrote %s", path)
    print(head + table)
    return metrics


@ntt_main("simulate")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
