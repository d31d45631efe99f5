"""Both training stages end to end on a tiny generated data set with the real pipeline and model:
fast_dev_run, perception -> e2e via init_from, eval from a checkpoint, gradients per stage, the
multirun CLI. Sizes are tiny (2 + 1 + 1 scenarios of 8 s, D = 32, 1-2 batches) for 2-core CI."""

from __future__ import annotations

import copy
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from fake_batch import fake_batch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tiny_run import CONF, compose_train, tiny

from ntt.cli.eval import evaluate
from ntt.cli.train import train
from ntt.lit.checkpoint import init_from
from ntt.lit.module import NTTLitModule


def is_plain(x) -> bool:
    if isinstance(x, dict):
        return all(isinstance(k, str) and is_plain(v) for k, v in x.items())
    if isinstance(x, list):
        return all(is_plain(v) for v in x)
    return x is None or isinstance(x, str | int | float | bool)


@pytest.mark.parametrize("stage", ["perception", "e2e"])
def test_fast_dev_run_both_stages(data_root, tmp_path, stage):
    metrics = train(compose_train(data_root, tmp_path, f"stage={stage}", "debug=fast_dev_run"))
    assert torch.isfinite(torch.tensor(metrics["train/loss"]))
    assert ("val/all/l2_stp3_avg" in metrics) == (stage == "e2e")  # the planner runs only end to end


@pytest.fixture(scope="module")
def perception_run(data_root, tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("logs")
    cfg = compose_train(data_root, log_dir, "experiment=perception")
    metrics = train(cfg)
    return log_dir, Path(cfg.paths.output_dir), metrics


def test_perception_checkpoint_loads_weights_only_with_plain_config(perception_run):
    _, run_dir, metrics = perception_run
    assert "val/loss" in metrics and "val/all/l2_stp3_avg" not in metrics
    # the perception experiment's validation scores the decoders (its learning curve), planning keys aside
    assert 0.0 <= metrics["val/all/map_map"] <= 1.0 and 0.0 <= metrics["val/all/det_map"] <= 1.0
    assert not any(k.startswith("val/all/col_") or k.endswith("/n") for k in metrics)
    ckpt_dir = run_dir / "checkpoints"
    ckpt = torch.load(ckpt_dir / "last.ckpt", map_location="cpu", weights_only=True)  # default-safe
    config = ckpt["hyper_parameters"]["config"]
    assert is_plain(config) and config["stage"]["name"] == "perception"
    assert OmegaConf.to_container(OmegaConf.load(ckpt_dir / "config.yaml")) == config
    assert list(ckpt_dir.glob("best-*.ckpt"))  # best by val/loss, beside last.ckpt
    assert (run_dir / "results.csv").is_file() and list((run_dir / "bev").glob("*.png"))


def test_init_from_loads_matching_weights_and_reports_keys(data_root, perception_run):
    log_dir, run_dir, _ = perception_run
    ckpt = run_dir / "checkpoints" / "last.ckpt"
    state = torch.load(ckpt, weights_only=True)["state_dict"]
    module = NTTLitModule.from_config(compose_train(data_root, log_dir, "experiment=table1_ntt"))
    report = init_from(module, ckpt)
    assert not report.missing and not report.unexpected and not report.mismatched
    own = module.state_dict()
    assert all(torch.equal(own[k], state[k]) for k in report.loaded)
    # another planner: its keys are missing, the perception planner's unexpected, the rest loads
    vad = NTTLitModule.from_config(compose_train(data_root, log_dir, "experiment=table1_vad"))
    report = init_from(vad, ckpt)
    assert report.missing and all(k.startswith("model.planner.") for k in report.missing)
    assert report.unexpected and all(k.startswith("model.planner.") for k in report.unexpected)
    assert any(k.startswith("model.encoder.") for k in report.loaded)
    # the same planner with other candidate features: its target head's first layer starts fresh
    ntt_path = NTTLitModule.from_config(
        compose_train(data_root, log_dir, "experiment=table1_ntt", "model.planner.path_features=false")
    )
    report = init_from(ntt_path, ckpt)
    assert report.mismatched == [
        "model.planner.target_head.g_1.0.weight: checkpoint [32, 4] vs model [32, 2]"
    ]


def test_init_from_another_model_size_is_refused_unless_non_strict(data_root, perception_run):
    log_dir, run_dir, _ = perception_run
    ckpt = run_dir / "checkpoints" / "last.ckpt"
    wider = ["experiment=table1_ntt", "model.map_decoder.ffn_dim=128"]  # the checkpoint's is 64
    module = NTTLitModule.from_config(compose_train(data_root, log_dir, *wider))
    before = {k: v.clone() for k, v in module.state_dict().items()}
    with pytest.raises(ValueError, match=r"another shape \(model\.map_decoder\.") as err:
        init_from(module, ckpt)
    assert "checkpoint [64, 32] vs model [128, 32]" in str(err.value) and "init_from_strict=false" in str(
        err.value
    )
    assert all(torch.equal(v, before[k]) for k, v in module.state_dict().items())  # nothing loaded
    report = init_from(module, ckpt, strict=False)
    assert report.mismatched and all(k.startswith("model.map_decoder.") for k in report.mismatched)
    assert any(k.startswith("model.encoder.") for k in report.loaded)
    # a key outside the planner that the checkpoint lacks (another depth) is refused too
    deeper = NTTLitModule.from_config(
        compose_train(data_root, log_dir, "experiment=table1_ntt", "model.map_decoder.num_layers=2")
    )
    with pytest.raises(ValueError, match="missing keys outside the planner"):
        init_from(deeper, ckpt)


def test_e2e_from_perception_then_eval_reproduces_the_metrics(data_root, perception_run):
    log_dir, _, _ = perception_run
    cfg = compose_train(data_root, log_dir, "experiment=table1_ntt")  # init_from = perception last.ckpt
    metrics = train(cfg)
    expected = {"val/all/l2_stp3_1s", "val/all/l2_stp3_avg", "val/all/col_box_3s", "val/turning/l2_stp3_avg"}
    assert expected <= set(metrics)
    assert not any(k.startswith(("val/l2_", "val/col_", "val/turn/")) for k in metrics)  # one key scheme
    assert "train/loss/plan_reg" in metrics and "train/loss_group/plan" in metrics
    run_dir = Path(cfg.paths.output_dir)
    rows = list(csv.DictReader((run_dir / "results.csv").open()))
    assert len(rows) == 1 and rows[0]["stage"] == "e2e" and float(rows[0]["val/all/l2_stp3_avg"]) >= 0
    # ntt-eval on the same batch as the last validation reproduces its numbers
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        ecfg = compose(
            config_name="eval",
            overrides=[
                f"ckpt_path={run_dir / 'checkpoints' / 'last.ckpt'}",
                f"paths.output_dir={log_dir / 'eval'}",
                "split=val",
                "limit_batches=1",
                "progress=false",
            ],
        )
    out = evaluate(ecfg)  # ntt-eval (outside Lightning) writes the validation loop's keys and values
    shared = [k for k in metrics if k in out]
    assert {"val/all/l2_uniad_3s", "val/all/col_box_avg", "val/turning/l2_stp3_avg", "val/all/n"} <= {*shared}
    assert "val/const_vel/all/l2_stp3_avg" in shared and "val/const_vel/turning/offroad_avg" in shared
    for k in shared:
        assert out[k] == pytest.approx(metrics[k], rel=1e-5, abs=1e-5, nan_ok=True), k
    assert "L2 avg" in (log_dir / "eval" / "metrics.md").read_text()
    assert json.loads((log_dir / "eval" / "metrics.json").read_text())["model"]["all/n"] > 0
    ecfg.split = "test"
    assert "test/all/map_map" in evaluate(ecfg)
    ecfg.split = "train"  # the training samples, in stored order: underfitting vs poor generalisation
    seen = evaluate(ecfg)
    assert seen["train/all/n"] == cfg.data.batch_size  # limit_batches=1
    assert seen["train/all/l2_stp3_avg"] != out["val/all/l2_stp3_avg"]


def _grads(module: NTTLitModule, batch) -> dict[str, bool]:
    module.train()
    loss, _ = module.objective(module(batch), batch)
    loss.backward()
    return {n: p.grad is not None for n, p in module.named_parameters() if p.requires_grad}


def test_e2e_every_parameter_gets_a_gradient(data_root, tmp_path):
    module = NTTLitModule.from_config(compose_train(data_root, tmp_path, "stage=e2e"))
    got = _grads(module, fake_batch(B=2, M=5, A=4, seed=0))
    assert all(got.values()), [n for n, g in got.items() if not g]


def test_zero_weight_group_gives_no_gradient(data_root, tmp_path):
    module = NTTLitModule.from_config(compose_train(data_root, tmp_path, "stage=e2e", "stage.weights.plan=0"))
    got = _grads(module, fake_batch(B=2, M=5, A=4, seed=1))
    completion = {n: g for n, g in got.items() if ".planner.completion." in n}  # used only by the plan
    assert completion and not any(completion.values())
    assert all(g for n, g in got.items() if ".planner.target_head." in n)  # the target loss still trains it


def test_perception_stage_does_not_run_the_planner(data_root, tmp_path):
    module = NTTLitModule.from_config(compose_train(data_root, tmp_path, "stage=perception"))
    batch = fake_batch(B=2, M=5, A=4, seed=2)
    assert "plan" not in module(batch)
    got = _grads(module, batch)
    assert not any(g for n, g in got.items() if n.startswith("model.planner."))
    assert all(g for n, g in got.items() if n.startswith("model.encoder."))


def test_nav_path_of_another_length_stops_the_step(data_root, tmp_path):
    module = NTTLitModule.from_config(compose_train(data_root, tmp_path, "stage=e2e"))
    batch = fake_batch(B=2, seed=3)
    batch["nav_path"] = batch["nav_path"][:, :8]
    with pytest.raises(ValueError, match="nav_points=10"):
        module(batch)


def test_ddp_on_two_cpu_processes_gives_the_single_process_test_metrics(data_root, perception_run, tmp_path):
    """trainer=ddp (2 CPU processes, gloo) through the real CLI: testing one set of weights over
    the test split sharded between the processes gives the single-process metrics (the metric
    states are summed over processes). 8 test samples, batch 2: 4 batches, or 2 per process."""
    _, run_dir, _ = perception_run
    common = [
        str(Path(sys.executable).with_name("ntt-train")),
        "experiment=table1_ntt",  # the planner's weights are the seeded initialisation in both runs
        f"init_from={run_dir / 'checkpoints' / 'last.ckpt'}",
        "train=false",
        "test=true",
        *tiny(data_root, tmp_path),
        "trainer.limit_test_batches=1.0",
    ]
    rows = {}
    for name, extra in {
        "single": ["trainer=cpu"],
        "ddp": [
            "trainer=ddp",
            "trainer.accelerator=cpu",
            "trainer.devices=2",
            "trainer.precision=32-true",
            "trainer.sync_batchnorm=false",
        ],
    }.items():
        proc = subprocess.run([*common, *extra, f"name={name}"], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        rows[name] = next(csv.DictReader((tmp_path / "train" / f"{name}_seed0" / "results.csv").open()))
    keys = [k for k in rows["single"] if k.startswith("test/") and ("l2_" in k or "col_" in k)]
    assert "test/all/l2_stp3_avg" in keys and "test/const_vel/all/l2_stp3_avg" in keys
    # each process saw its own half: the summed count is the split's, not twice it
    assert float(rows["single"]["test/all/n"]) == float(rows["ddp"]["test/all/n"]) == 8
    for k in keys:  # an empty subset (the tiny test split need not turn) is NaN in both
        assert float(rows["ddp"][k]) == pytest.approx(
            float(rows["single"][k]), rel=1e-4, abs=1e-4, nan_ok=True
        ), k


def test_multirun_cli_two_jobs_own_dirs_and_one_results_table(data_root, tmp_path):
    cmd = [
        str(Path(sys.executable).with_name("ntt-train")),
        "-m",
        "experiment=quickstart",
        "model/planner=ntt,no_target",
        "logger=many",
        *tiny(data_root, tmp_path),
    ]
    env = {**os.environ, "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    sweep = tmp_path / "train" / "multirun" / "quickstart"
    rows = list(csv.DictReader((sweep / "results.csv").open()))
    assert [r["planner"] for r in rows] == ["NTTPlanner", "NoTargetPlanner"]
    assert "val/all/l2_stp3_avg" in (sweep / "results.md").read_text()
    jobs = sorted(p.parent.parent for p in sweep.rglob("checkpoints/last.ckpt"))
    assert len(jobs) == 2
    for job in jobs:
        assert (job / ".hydra" / "config.yaml").is_file() and (job / "checkpoints" / "config.yaml").is_file()
        assert (job / "wandb_id.txt").is_file() and (job / "csv" / "metrics.csv").is_file()
        assert list((job / "tensorboard").glob("events.*"))
    assert [j.name for j in jobs] == ["0", "1"]  # deterministic job folders
    no_target = OmegaConf.load(jobs[1] / "checkpoints" / "config.yaml")
    assert no_target.model.planner._target_.endswith("NoTargetPlanner")
    assert no_target.stage.weights.target == 0.0  # no target module: L_target switched off, visibly


# ---------------------------------------------------------------- objective and schedule (unit)


class _Term(torch.nn.Module):
    """A stand-in LossTerm returning fixed sub-terms and counting its calls."""

    def __init__(self, weight: float, **parts: float):
        super().__init__()
        self.weight, self.parts, self.calls = weight, parts, 0

    def forward(self, outputs, batch):
        self.calls += 1
        return {k: torch.tensor(self.weight * v) for k, v in self.parts.items()}


def test_objective_weighted_sum_and_zero_weight_not_computed():
    from ntt.lit.objective import Objective

    a, b, c = _Term(1.0, a1=2.0, a2=1.0), _Term(0.5, b1=4.0), _Term(0.0, c1=100.0)
    obj = Objective(
        {"g1": {"a": a}, "g2": {"b": b, "c": c}, "g3": {"d": _Term(1.0, d1=7.0)}},
        {"g1": 1.0, "g2": 0.25, "g3": 0.0},
    )
    total, logs = obj({}, {})
    assert total.item() == pytest.approx(1.0 * 3.0 + 0.25 * 2.0)
    assert logs["loss/a1"] == 2.0 and logs["loss/b1"] == 2.0 and logs["loss_group/g2"] == 2.0
    assert c.calls == 0 and "loss/c1" not in logs and "loss/d1" not in logs  # weight 0: never called
    with pytest.raises(ValueError, match="must be >= 0"):
        Objective({"g": {"a": a}}, {"g": -0.1})
    with pytest.raises(ValueError, match="must be >= 0"):
        Objective({"g": {"a": _Term(-1.0, x=1.0)}}, {"g": 1.0})
    with pytest.raises(ValueError, match="must match"):
        Objective({"g": {"a": a}}, {"h": 1.0})


def test_warmup_then_cosine_schedule_hand_worked():
    from ntt.lit.optim import OptimConfig, lr_factor

    cfg = OptimConfig(warmup_steps=10, warmup_ratio=0.5, min_lr_ratio=0.0)
    assert lr_factor(0, 110, cfg) == pytest.approx(0.5)
    assert lr_factor(5, 110, cfg) == pytest.approx(0.75)  # linear warm-up
    assert lr_factor(10, 110, cfg) == pytest.approx(1.0)  # peak
    assert lr_factor(60, 110, cfg) == pytest.approx(0.5)  # cosine half way
    assert lr_factor(110, 110, cfg) == pytest.approx(0.0)  # end
    with pytest.raises(ValueError, match="lr > 0"):
        OptimConfig(lr=0.0)


def test_adamw_implementations_give_the_reference_update():
    from ntt.lit.optim import IMPLEMENTATIONS, OptimConfig, build_optimizer

    torch.manual_seed(0)
    ref = torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 3))
    x = torch.randn(16, 5)
    results = {}
    for impl in IMPLEMENTATIONS:
        model = copy.deepcopy(ref)
        opt, sched = build_optimizer(model, OptimConfig(lr=1e-2, warmup_steps=2, implementation=impl), 10)
        for _ in range(5):
            opt.zero_grad()
            model(x).square().mean().backward()
            opt.step()
            sched.step()
        results[impl] = torch.cat([p.detach().flatten() for p in model.parameters()])
    moved = (results["for_loop"] - torch.cat([p.detach().flatten() for p in ref.parameters()])).abs().max()
    assert moved > 1e-3  # the steps did something
    for impl, params in results.items():
        torch.testing.assert_close(params, results["for_loop"], rtol=1e-5, atol=1e-6, msg=impl)
    with pytest.raises(ValueError, match="implementation"):
        OptimConfig(implementation="apex")


def test_auto_adamw_kernel_avoids_fused_under_mixed_precision_with_clipping():
    from ntt.lit.optim import resolve_implementation

    assert resolve_implementation("auto", "32-true", 35.0) == "fused"
    assert resolve_implementation("auto", "bf16-mixed", None) == "fused"
    assert resolve_implementation("auto", "bf16-mixed", 35.0) == "foreach"
    assert resolve_implementation("auto", "16-mixed", 35.0) == "foreach"
    assert resolve_implementation("for_loop", "bf16-mixed", 35.0) == "for_loop"


def test_fast_dev_run_in_bf16_mixed_precision_with_clipping(data_root, tmp_path):
    """conf/trainer/gpu.yaml's precision with the CPU trainer: the default AdamW kernel must work
    with gradient clipping there (Lightning refuses a fused AdamW under mixed precision)."""
    cfg = compose_train(data_root, tmp_path, "debug=fast_dev_run", "trainer.precision=bf16-mixed")
    assert cfg.trainer.gradient_clip_val > 0 and cfg.optim.implementation == "auto"
    assert torch.isfinite(torch.tensor(train(cfg)["train/loss"]))
