"""Reproduce the paper's Tables 1-3 (and more) on the embedded procedural world, on a CPU.

    .venv/bin/python scripts/reproduce_paper.py            # default preset, <= 90 min on 2 cores
    .venv/bin/python scripts/reproduce_paper.py --fast     # a quick look (~10 min; not comparable)

What it does (each step resumes: a rerun skips finished trainings and evaluations):
 1. stage 1 (perception) once: ``ntt-train experiment=perception budget=<preset>``;
 2. stage 2 for every learned planner (vad, no_target, target_emb, target_cmd, ntt, ego_mlp) and
    seed, each from that stage-1 checkpoint (``experiment=table*_<planner>``);
 3. evaluates every stage-2 checkpoint (best by val/all/l2_stp3_avg) and the rule-based planners
    (const_vel, nav_follow: the stage-1 checkpoint with the planner swapped) on the held-out test
    towns with the full EvalSuite;
 4. the real nuScenes scenes (ScenarioNet reader, ``../shared/data``): zero-shot, and fine-tuned
    (2 folds: fine-tune on one scene, test on the other; both folds pooled);
 5. the navigation-robustness sweep (ntt, target_cmd, vad, nav_follow) with plots;
 6. closed loop (``ntt-sim``, docs/simulation.md): every planner of step 3, PDM-Closed and the
    expert, each seed, driven through the held-out towns with reactive traffic; the closed-loop table beside
    the open-loop one, and whether their rankings agree;
 7. pictures (ntt-viz: ntt vs vad side by side, worst samples);
 and writes ``results/<preset>/``: tables.md (Tables 1-3, subsets, real scenes), robustness.md
 + nav_robustness.png, raw_metrics.csv (every value), times.md (wall time per step), findings.md
 (the findings with paired differences and their bootstrap intervals, docs/metrics.md).

**Ego status (LEAK)**: by default every learned planner gets the ego status (speed,
acceleration, yaw rate; ``model.planner.use_ego_status=true``), as VAD's BEV encoder does through
the CAN bus in the paper's setting; ``--ego-status off`` trains without it. The ``ego_mlp`` row
(ego history + status only) shows what that input alone gives.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import hydra
from hydra import compose, initialize_config_dir

from ntt.evaluation.loading import load_module
from ntt.evaluation.paired import paired_table
from ntt.evaluation.robustness import METRICS, perturbation_grid, plot_robustness, robustness_table
from ntt.evaluation.runner import MODEL, evaluate, evaluate_perturbations
from ntt.evaluation.tables import (
    Column,
    horizon_columns,
    markdown_table,
    mean_std,
    subset_table,
    write_long_csv,
)
from ntt.metrics.suite import EvalSuite
from ntt.paths import REPO_ROOT, conf_dir

PRESETS = {  # preset -> budget config (conf/budget), seeds and closed-loop routes (of 20 s)
    "default": {"budget": "repro", "seeds": (0, 1, 2), "sim_routes": 20},
    "fast": {"budget": "repro_fast", "seeds": (0,), "sim_routes": 4},
}
EXPERIMENTS = {  # learned planner -> its paper-row experiment (conf/experiment)
    "vad": "table1_vad",
    "no_target": "table2_no_target",
    "target_emb": "table3_target_emb",
    "target_cmd": "table3_target_cmd",
    "ntt": "table1_ntt",
    "ego_mlp": "table1_ego_mlp",
}
RULE_BASED = ("const_vel", "nav_follow")
ROBUSTNESS = ("ntt", "target_cmd", "vad", "nav_follow")
ROBUSTNESS_SUBSETS = ("all", "turning")  # the sweep reports these (fewer subsets: a faster sweep)
REAL_SCENES = ("scene-0061.pkl", "scene-0103.pkl")
L2 = horizon_columns("l2_stp3", "L2", "m")
COL_VAD = horizon_columns("col_vad", "col", "%")
TABLE1B = horizon_columns("l2_uniad", "L2@t", "m") + horizon_columns("col_box", "col box", "%")
TABLE1C = [
    Column("offroad_avg", "off-road (%)"),
    Column("boundary_cross_avg", "boundary cross (%)"),
    Column("heading_err_deg", "heading err (deg)"),
    Column("target_err", "target err (m)"),
    Column("target_miss", "target miss (%)"),
    Column("map_map", "map mAP"),
    Column("det_map", "det mAP"),
    Column("motion_minade", "minADE (m)"),
    Column("motion_minfde", "minFDE (m)"),
    Column("motion_mr", "MR (%)"),
]
SUBSETS = ("all", "turning", "decision", "straight", "cmd_left", "cmd_right", "cmd_straight")
EXPERT = "expert"  # ntt-sim's log replay through the tracker: the closed-loop ceiling
PDM_CLOSED = "pdm_closed"  # the field's rule-based closed-loop reference
CLOSED_LOOP = [
    Column("cls", "CLS"),
    Column("pdms", "PDMS"),
    Column("no_at_fault_collisions", "NC"),
    Column("drivable_area_compliance", "DAC"),
    Column("ego_progress", "EP"),
    Column("time_to_collision_within_bound", "TTC"),
    Column("ego_is_comfortable", "C"),
    Column("collisions_per_km", "col / km"),
    Column("wrong_exit", "wrong exit"),
]


class Clock:
    """Wall time per step, written to times.md."""

    def __init__(self) -> None:
        self.start, self.steps = time.perf_counter(), []

    def step(self, name: str, t0: float) -> None:
        self.steps.append((name, time.perf_counter() - t0))
        print(f"=== {name}: {self.steps[-1][1]:.0f} s", flush=True)

    def table(self) -> str:
        rows = [f"| {n} | {s:.0f} |" for n, s in self.steps]
        total = time.perf_counter() - self.start
        return "\n".join(["| step | wall time (s) |", "|---|---|", *rows, f"| total | {total:.0f} |"]) + "\n"


def train(args: list[str]) -> None:
    """One ``ntt-train`` run in a subprocess (its own progress bar; memory freed after)."""
    cmd = [sys.executable, "-m", "ntt.cli.train", *args]
    print("$ ntt-train " + " ".join(args), flush=True)
    subprocess.run(cmd, check=True, cwd=REPO_ROOT)


def run_dir(name: str, seed: int) -> Path:
    return REPO_ROOT / "logs" / "train" / f"{name}_seed{seed}"


def resume_flag(name: str, seed: int) -> str:
    return "true" if (run_dir(name, seed) / "checkpoints" / "last.ckpt").is_file() else "false"


def best_ckpt(name: str, seed: int) -> Path:
    ckpts = sorted((run_dir(name, seed) / "checkpoints").glob("best-*.ckpt"))
    return ckpts[-1] if ckpts else run_dir(name, seed) / "checkpoints" / "last.ckpt"


def data_module(overrides: list[str]):
    """The (prepared, test-split) data module of ``conf/train.yaml`` + overrides."""
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=overrides)
    dm = hydra.utils.instantiate(cfg.data)
    dm.prepare_data()
    dm.setup("test")
    return dm


def save_eval(path: Path, result) -> dict:
    """Write an EvalResult's metrics (model, const_vel) and cost as JSON at ``path``."""
    out = {"metrics": result.metrics[MODEL], "const_vel": result.metrics.get("const_vel", {})}
    out.update(samples=result.samples, seconds=result.seconds)
    # the model's per-sample scores, for the paired intervals of findings.md
    out["scores"] = {k: v.tolist() for k, v in result.scores.get(MODEL, {}).items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    return out


def cached_eval(path: Path, fn) -> dict:
    """The metrics JSON at ``path``, computed by ``fn()`` (-> EvalResult) when absent."""
    return json.loads(path.read_text()) if path.is_file() else save_eval(path, fn())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fast", action="store_true", help="the small preset (one seed, small data)")
    ap.add_argument(
        "--ego-status", choices=("on", "off"), default="on", help="LEAK switch of the learned planners"
    )
    ap.add_argument("--seeds", type=int, nargs="*", help="stage-2 seeds (default: the preset's)")
    ap.add_argument("--out", type=Path, help="results folder (default results/<preset>)")
    ap.add_argument("--no-real", action="store_true", help="skip the real-scene (ScenarioNet) tables")
    ap.add_argument("--no-robustness", action="store_true", help="skip the navigation-robustness sweep")
    ap.add_argument("--no-sim", action="store_true", help="skip the closed-loop runs (ntt-sim)")
    args = ap.parse_args()
    preset_name = "fast" if args.fast else "default"
    preset = PRESETS[preset_name]
    budget, seeds = preset["budget"], tuple(args.seeds if args.seeds else preset["seeds"])
    tag = budget + ("" if args.ego_status == "on" else "_noego")
    out = args.out or REPO_ROOT / "results" / (preset_name + ("" if args.ego_status == "on" else "_noego"))
    raw = out / "raw"
    ego = [f"model.planner.use_ego_status={'true' if args.ego_status == 'on' else 'false'}"]
    clock = Clock()

    # 1. stage 1, once
    t0 = time.perf_counter()
    stage1 = f"{budget}_perception"
    train(
        [
            "experiment=perception",
            f"budget={budget}",
            f"name={stage1}",
            "seed=0",
            f"resume={resume_flag(stage1, 0)}",
        ]
    )
    stage1_ckpt = run_dir(stage1, 0) / "checkpoints" / "last.ckpt"
    clock.step("stage 1 (perception, seed 0)", t0)

    # 2. stage 2 per planner and seed
    t0 = time.perf_counter()
    for planner, exp in EXPERIMENTS.items():
        for seed in seeds:
            name = f"{tag}_{planner}"
            extra = [] if planner == "ego_mlp" else ego
            train(
                [
                    f"experiment={exp}",
                    f"budget={budget}",
                    f"name={name}",
                    f"seed={seed}",
                    f"init_from={stage1_ckpt}",
                    f"resume={resume_flag(name, seed)}",
                    *extra,
                ]
            )
    clock.step(f"stage 2 ({len(EXPERIMENTS)} planners x {len(seeds)} seeds)", t0)

    # 3. test evaluation (held-out towns)
    t0 = time.perf_counter()
    models = {(p, s): best_ckpt(f"{tag}_{p}", s) for p in EXPERIMENTS for s in seeds}
    models.update({(p, None): stage1_ckpt for p in RULE_BASED})
    test_dm = data_module(["experiment=perception", f"budget={budget}"])
    runs: dict[str, dict[str, list[dict]]] = {"test": {}}
    per_sample: dict[str, dict[str, list[dict]]] = {}  # dataset -> planner -> per-seed scores
    records = []

    def eval_model(dataset: str, planner: str, seed, ckpt: Path, loader) -> dict:
        key = f"{dataset}/{planner}_seed{seed}" if seed is not None else f"{dataset}/{planner}"
        swap = planner if planner in RULE_BASED else None
        res = cached_eval(
            raw / f"{key}.json",
            lambda: evaluate(
                load_module(ckpt, planner=swap)[0], loader, EvalSuite(), description=key, per_sample=True
            ),
        )
        runs.setdefault(dataset, {}).setdefault(planner, []).append(res["metrics"])
        per_sample.setdefault(dataset, {}).setdefault(planner, []).append(res.get("scores", {}))
        records.append(
            {
                "dataset": dataset,
                "planner": planner,
                "seed": seed,
                "perturbation": "none",
                "metrics": res["metrics"],
            }
        )
        return res

    for (planner, seed), ckpt in models.items():
        eval_model("test", planner, seed, ckpt, test_dm.test_dataloader())
    clock.step("test evaluation", t0)

    # 4. real scenes: zero-shot and fine-tuned (2 folds, pooled)
    real_dir = REPO_ROOT.parent / "shared" / "data" / "scenarionet_nuscenes_mini"
    if not args.no_real and all((real_dir / f).is_file() for f in REAL_SCENES):
        t0 = time.perf_counter()
        real_dm = data_module(["data=scenarionet"])
        for (planner, seed), ckpt in models.items():
            eval_model("real_zero_shot", planner, seed, ckpt, real_dm.test_dataloader())
        clock.step("real scenes, zero-shot", t0)
        t0 = time.perf_counter()
        finetune_real(models, seeds, tag, ego, raw, runs, records)
        clock.step("real scenes, fine-tuned (2 folds)", t0)
    else:
        print(f"=== real scenes skipped (--no-real or no files in {real_dir})")

    # 5. navigation robustness
    robust = []
    if not args.no_robustness:
        t0 = time.perf_counter()
        grid = perturbation_grid()
        for planner in ROBUSTNESS:
            for seed in (None,) if planner in RULE_BASED else seeds:
                paths = [raw / "robustness" / f"{planner}_seed{seed}_{p.name}.json" for p in grid]
                if not all(
                    path.is_file() for path in paths
                ):  # one pass: the scene once, the planner per error
                    module = load_module(
                        models[(planner, seed)], planner=planner if planner in RULE_BASED else None
                    )[0]
                    results = evaluate_perturbations(
                        module,
                        test_dm.test_dataloader(),
                        [(p, EvalSuite(perception=False, subsets=ROBUSTNESS_SUBSETS)) for p in grid],
                        references=(),
                        description=f"robustness {planner} seed {seed}",
                    )
                    for path, res in zip(paths, results, strict=True):
                        save_eval(path, res)
                for p, path in zip(grid, paths, strict=True):
                    metrics = json.loads(path.read_text())["metrics"]
                    robust.append({"planner": planner, "seed": seed, "perturbation": p, "metrics": metrics})
        plot_robustness(robust, out / "nav_robustness.png")
        text = [
            "# Navigation robustness (test split, held-out towns)\n",
            "Each error is applied at test time to the navigation path the model sees; heading error is "
            "against the clean path. Mean ± std over seeds. Plot: nav_robustness.png.\n",
        ]
        for metric, label in METRICS.items():
            text += [f"\n## {label}\n\n", robustness_table(robust, metric)]
        (out / "robustness.md").write_text("".join(text))
        records += [{**r, "dataset": "test", "perturbation": r["perturbation"].name} for r in robust]
        clock.step("navigation robustness", t0)

    # 6. closed loop
    if not args.no_sim:
        t0 = time.perf_counter()
        references = [((PDM_CLOSED, None), stage1_ckpt), ((EXPERT, None), stage1_ckpt)]
        for (planner, seed), ckpt in [*models.items(), *references]:
            key = f"{planner}_seed{seed}" if seed is not None else planner
            metrics = closed_loop(
                ckpt, planner if seed is None else None, preset["sim_routes"], raw / "sim" / key
            )
            runs.setdefault("closed_loop", {}).setdefault(planner, []).append(metrics)
            records.append(
                {
                    "dataset": "closed_loop",
                    "planner": planner,
                    "seed": seed,
                    "perturbation": "none",
                    "metrics": metrics,
                }
            )
        clock.step(f"closed loop ({preset['sim_routes']} routes x 20 s per planner and seed)", t0)

    # 7. pictures
    t0 = time.perf_counter()
    figures(models, seeds, out / "figures")
    clock.step("figures", t0)

    write_tables(out, runs, per_sample, preset_name, args.ego_status, seeds)
    write_long_csv(
        out / "raw_metrics.csv", [{k: ("" if v is None else v) for k, v in r.items()} for r in records]
    )
    (out / "times.md").write_text(clock.table())
    print(clock.table())
    print(f"results: {out}")


def closed_loop(ckpt: Path, planner: str | None, routes: int, out: Path) -> dict:
    """``ntt-sim`` of ``ckpt`` (its own planner, or the rule-based ``planner``) on ``routes`` routes
    with reactive traffic into ``out``; its metrics as ``all/<key>`` (cached in out/metrics.json)."""
    done = out / "metrics.json"
    if not done.is_file():
        from ntt.cli.sim import run as simulate  # the closed-loop tool, run in this process

        overrides = [f"ckpt_path={ckpt}", f"sim.num_routes={routes}", "progress=false", "animate=1"]
        overrides += [f"paths.output_dir={out}"] + ([f"planner={planner}"] if planner else [])
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            simulate(compose("simulate", overrides=overrides))
    return {f"all/{k}": v for k, v in json.loads(done.read_text()).items()}


def rank_agreement(runs, planners: list[str]) -> str:
    """Do open-loop L2 (lower is better) and closed-loop CLS (higher is better) rank the planners
    alike? Spearman's rho over the planners' means (no ties assumed), and the two orders."""
    l2 = {p: mean_std([m["all/l2_stp3_avg"] for m in runs["test"][p]])[0] for p in planners}
    cls = {p: mean_std([m["all/cls"] for m in runs["closed_loop"][p]])[0] for p in planners}
    by_l2, by_cls = sorted(planners, key=l2.get), sorted(planners, key=lambda p: -cls[p])
    n = len(planners)
    d2 = sum((by_l2.index(p) - by_cls.index(p)) ** 2 for p in planners)
    rho = 1 - 6 * d2 / (n * (n * n - 1)) if n > 1 else math.nan
    return (
        f"Open loop (test L2 avg, best first): {', '.join(by_l2)}\n\n"
        f"Closed loop (CLS, best first): {', '.join(by_cls)}\n\n"
        f"Spearman's rho between the two rankings: {rho:.2f} (1: the same order, -1: reversed)\n"
    )


def finetune_real(models, seeds, tag, ego, raw, runs, records) -> None:
    """Fine-tune every learned stage-2 model on one real scene, test on the other; both folds pooled."""
    folds = [(REAL_SCENES[0], REAL_SCENES[1]), (REAL_SCENES[1], REAL_SCENES[0])]
    for planner, exp in EXPERIMENTS.items():
        for seed in seeds:
            path = raw / f"real_fine_tuned/{planner}_seed{seed}.json"
            if not path.is_file():
                suite, result = EvalSuite(), None
                for k, (train_scene, test_scene) in enumerate(folds):
                    name = f"{tag}_finetune_{planner}_fold{k}"
                    splits = [
                        f"data.splits.train=[{train_scene}]",
                        f"data.splits.val=[{train_scene}]",
                        f"data.splits.test=[{test_scene}]",
                    ]
                    extra = [] if planner == "ego_mlp" else ego
                    train(
                        [
                            f"experiment={exp}",
                            "budget=finetune",
                            "data=scenarionet",
                            *splits,
                            f"name={name}",
                            f"seed={seed}",
                            f"init_from={models[(planner, seed)]}",
                            f"resume={resume_flag(name, seed)}",
                            *extra,
                        ]
                    )
                    module, cfg = load_module(run_dir(name, seed) / "checkpoints" / "last.ckpt")
                    dm = hydra.utils.instantiate(cfg.data)
                    dm.prepare_data()
                    dm.setup("test")
                    result = evaluate(
                        module,
                        dm.test_dataloader(),
                        suite,
                        references=(),
                        reset=k == 0,
                        description=f"fine-tuned {planner} fold {k}",
                    )
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps({"metrics": result.metrics[MODEL]}, indent=1))
            metrics = json.loads(path.read_text())["metrics"]
            runs.setdefault("real_fine_tuned", {}).setdefault(planner, []).append(metrics)
            records.append(
                {
                    "dataset": "real_fine_tuned",
                    "planner": planner,
                    "seed": seed,
                    "perturbation": "none",
                    "metrics": metrics,
                }
            )


def figures(models, seeds, out: Path) -> None:
    """ntt-viz: ntt vs vad side by side (first seed) and the worst samples of ntt."""
    seed = seeds[0]
    args = [
        f"ckpt_path={models[('ntt', seed)]}",
        f"compare_ckpt={models[('vad', seed)]}",
        f"out_dir={out}",
        "num_samples=6",
        "worst_k=9",
    ]
    print("$ ntt-viz " + " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "ntt.cli.viz", *args], check=True, cwd=REPO_ROOT)


PAIRED = [  # (A, B, subset, score) rows of the paired differences in findings.md
    *[("ntt", "no_target", subset, score) for subset in ("all", "turning") for score in ("col_rate", "l2")],
    *[
        (a, b, subset, "l2")
        for subset in ("turning", "decision")
        for a, b in (("ntt", "target_emb"), ("target_emb", "target_cmd"))
    ],
]


def findings(runs, per_sample) -> str:
    """findings.md: the paper's two findings checked on the numbers (means over seeds), per data set,
    with the paired differences and their bootstrap intervals over samples and seeds."""

    def m(dataset: str, planner: str, key: str) -> float:
        return mean_std([r.get(key, math.nan) for r in runs.get(dataset, {}).get(planner, [])])[0]

    lines = ["# The paper's findings, checked on these numbers (means over seeds)\n"]
    for dataset in (d for d in runs if d != "closed_loop"):
        lines.append(f"\n## {dataset}\n\n")
        l2 = {p: m(dataset, p, "all/l2_stp3_avg") for p in ("no_target", "ntt")}
        for mode in ("vad", "box"):
            col = {p: m(dataset, p, f"all/col_{mode}_avg") for p in ("no_target", "ntt")}
            holds = (
                col["ntt"] < col["no_target"] and abs(l2["ntt"] - l2["no_target"]) <= 0.1 * l2["no_target"]
            )
            lines.append(
                f"- (a, collision {mode}) target module: collision avg {col['no_target']:.2f} % -> "
                f"{col['ntt']:.2f} %, L2 avg {l2['no_target']:.3f} -> {l2['ntt']:.3f} m: "
                f"**{'holds' if holds else 'does not hold'}** "
                "(lower collision and L2 within 10 %)\n"
            )
        turn = {p: m(dataset, p, "turning/l2_stp3_avg") for p in ("ntt", "target_emb", "target_cmd")}
        holds = turn["ntt"] < turn["target_emb"] < turn["target_cmd"]
        lines.append(
            f"- (b) turning L2 avg: path (ntt) {turn['ntt']:.3f}, embedding {turn['target_emb']:.3f}, "
            f"command {turn['target_cmd']:.3f} m: path < embedding < command "
            f"**{'holds' if holds else 'does not hold'}**\n"
        )
        if dataset in per_sample:
            lines += [
                "\nPaired differences A - B on the same samples (mean over seeds per sample; 95 % "
                "percentile interval of 2,000 bootstrap resamples of the samples and, independently "
                "for A and B, of the seeds: ntt.evaluation.paired). (a) asks for ntt lower on "
                "collision at no worse L2, (b) for ntt < target_emb < target_cmd on turning and "
                "decision L2.\n\n",
                paired_table(per_sample[dataset], PAIRED),
            ]
    if "closed_loop" in runs:
        c = {
            p: {k: m("closed_loop", p, f"all/{k}") for k in ("cls", "collisions_per_km", "wrong_exit")}
            for p in ("no_target", "ntt", "target_emb", "target_cmd")
        }
        fewer = c["ntt"]["collisions_per_km"] < c["no_target"]["collisions_per_km"]
        order = c["ntt"]["cls"] > c["target_emb"]["cls"] > c["target_cmd"]["cls"]
        lines += [
            "\n## closed loop (ntt-sim, reactive traffic)\n\n",
            f"- (a) target module: at-fault collisions per km {c['no_target']['collisions_per_km']:.2f} -> "
            f"{c['ntt']['collisions_per_km']:.2f}, CLS {c['no_target']['cls']:.3f} -> {c['ntt']['cls']:.3f}: "
            f"fewer collisions **{'holds' if fewer else 'does not hold'}**\n",
            f"- (b) CLS path (ntt) {c['ntt']['cls']:.3f}, embedding {c['target_emb']['cls']:.3f}, command "
            f"{c['target_cmd']['cls']:.3f}; wrong exits {c['ntt']['wrong_exit']:.2f} / "
            f"{c['target_emb']['wrong_exit']:.2f} / {c['target_cmd']['wrong_exit']:.2f}: path > embedding > "
            f"command **{'holds' if order else 'does not hold'}**\n",
        ]
    return "".join(lines)


def write_tables(out: Path, runs, per_sample, preset: str, ego_status: str, seeds) -> None:
    """tables.md: Tables 1-3 and the subset breakdown per data set."""
    order = ["const_vel", "nav_follow", "ego_mlp", "vad", "no_target", "target_emb", "target_cmd", "ntt"]
    titles = {
        "test": "procedural test towns (held-out style)",
        "real_zero_shot": "real nuScenes scenes, zero-shot (trained on procedural towns only)",
        "real_fine_tuned": "real nuScenes scenes, fine-tuned "
        "(2 folds: tuned on one scene, tested on the other)",
        "closed_loop": "closed loop: ntt-sim on the held-out towns, reactive traffic (docs/simulation.md; "
        "CLS / PDMS and their sub-scores: docs/metrics.md, mean ± std over seeds of the mean over routes)",
    }
    lines = [
        f"# Results ({preset} preset, stage-2 seeds {list(seeds)}, ego status {ego_status.upper()}"
        f"{' (LEAK)' if ego_status == 'on' else ''})\n\n",
        "Mean ± sample std over seeds. L2: `stp3` = average up to t (ST-P3 / VAD), `uniad` (L2@t) = at t. "
        "Collision `vad`: VAD's `plan_obj_box_col` exactly (0.5 m occupancy grid of vehicles, "
        "pedestrians and cyclists drawn by OpenCV 4.7's fillPoly rule, ego footprint shifted 0.5 m "
        "forward, not rotated; a step where the GT collides scores 0 and stays in the mean); "
        "`box`: exact oriented boxes with the plan's heading (from motion above 0.5 m per step), "
        "over the steps where the GT does not collide. "
        "Definitions: src/ntt/metrics/ and docs/metrics.md.\n",
    ]
    for dataset, per in runs.items():
        rows = {p: per[p] for p in order if p in per}
        if dataset == "closed_loop":
            rows = {p: per[p] for p in [*order, PDM_CLOSED, EXPERT] if p in per}
            lines += [
                f"\n# {titles[dataset]}\n\n",
                markdown_table(rows, CLOSED_LOOP, digits=3),
                "\n" + rank_agreement(runs, [p for p in order if p in per and p in runs["test"]]),
            ]
            continue
        lines.append(f"\n# {titles.get(dataset, dataset)}\n")
        lines += [
            "\n## Table 1: all planners (L2 stp3, collision vad)\n\n",
            markdown_table(rows, L2 + COL_VAD),
        ]
        lines += ["\n## Table 1b: L2 at t (UniAD) and box collision\n\n", markdown_table(rows, TABLE1B)]
        lines += ["\n## Table 1c: other metrics\n\n", markdown_table(rows, TABLE1C)]
        t2 = {p: rows[p] for p in ("no_target", "ntt") if p in rows}
        lines += ["\n## Table 2: without / with the target module\n\n", markdown_table(t2, L2 + COL_VAD)]
        t3 = {p: rows[p] for p in ("vad", "target_emb", "target_cmd", "ntt") if p in rows}
        lines += ["\n## Table 3: turning subset\n\n", markdown_table(t3, L2 + COL_VAD, subset="turning")]
        lines += ["\n## Subsets: L2 avg (m, stp3)\n\n", subset_table(rows, "l2_stp3_avg", SUBSETS)]
        lines += ["\n## Subsets: collision avg (%, vad)\n\n", subset_table(rows, "col_vad_avg", SUBSETS)]
    (out / "tables.md").write_text("".join(lines))
    (out / "findings.md").write_text(findings(runs, per_sample))
    print((out / "findings.md").read_text())
    print((out / "tables.md").read_text())


if __name__ == "__main__":
    main()
