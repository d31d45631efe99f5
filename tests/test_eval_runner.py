"""The evaluation loop: the same checkpoint gives the same metrics with 0 / 1 / 2 loader workers and
any batch size; a navigation perturbation reaches the model but not the heading reference."""

from __future__ import annotations

import math

import hydra
import numpy as np
import pytest
import torch
from tiny_run import compose_train

from ntt.evaluation.runner import MODEL, evaluate, evaluate_perturbations
from ntt.lit.module import NTTLitModule
from ntt.metrics.suite import EvalSuite
from ntt.planning.nav_perturb import NavPerturbation


@pytest.fixture(scope="module")
def setup(data_root, tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("logs")
    cfg = compose_train(data_root, log_dir, "stage=e2e", "data.num_test=2")
    torch.manual_seed(0)
    module = NTTLitModule.from_config(cfg).eval()
    dm = hydra.utils.instantiate(cfg.data)
    dm.prepare_data()
    dm.setup("test")
    return cfg, module, dm


def _loader(cfg, batch_size: int, workers: int):
    dm = hydra.utils.instantiate(cfg.data, batch_size=batch_size, num_workers=workers)
    dm.setup("test")
    return dm.test_dataloader()


def _same(a: dict[str, float], b: dict[str, float]) -> list[str]:
    """Keys whose values differ (NaN == NaN; 1e-5 relative for float summation order)."""
    assert a.keys() == b.keys()
    return [
        k
        for k in a
        if not (math.isnan(a[k]) and math.isnan(b[k])) and a[k] != pytest.approx(b[k], rel=1e-5, abs=1e-6)
    ]


def test_metrics_do_not_depend_on_workers_or_batch_size(setup):
    cfg, module, dm = setup
    ref = evaluate(module, _loader(cfg, 4, 0), EvalSuite(), progress=False)
    assert ref.samples == len(dm.datasets["test"]) and ref.metrics[MODEL]["all/n"] > 0
    for batch_size, workers in ((4, 1), (4, 2), (1, 0), (3, 2)):
        other = evaluate(module, _loader(cfg, batch_size, workers), EvalSuite(), progress=False)
        for name in ref.metrics:
            assert not _same(ref.metrics[name], other.metrics[name]), (batch_size, workers, name)


def test_a_perturbed_path_changes_the_plan_of_a_path_planner(setup):
    cfg, module, _ = setup
    clean = evaluate(module, _loader(cfg, 4, 0), EvalSuite(perception=False), progress=False).metrics[MODEL]
    wrong = evaluate(
        module,
        _loader(cfg, 4, 0),
        EvalSuite(perception=False),
        NavPerturbation(lateral_m=10.0),
        progress=False,
    ).metrics[MODEL]
    assert clean["all/n"] == wrong["all/n"]
    assert clean["all/l2_stp3_avg"] != wrong["all/l2_stp3_avg"]  # ntt reads the path
    # the const_vel reference never reads the path: identical with and without the error
    cv = [
        evaluate(module, _loader(cfg, 4, 0), EvalSuite(perception=False), p, progress=False).metrics[
            "const_vel"
        ]
        for p in (None, NavPerturbation(lateral_m=10.0))
    ]
    assert not _same(*cv)


def test_one_pass_over_perturbations_equals_separate_passes(setup):
    cfg, module, _ = setup
    grid = [
        None,
        NavPerturbation(lateral_m=5.0),
        NavPerturbation(wrong_turn=True),
        NavPerturbation(drop_points=3),
    ]
    joint = evaluate_perturbations(
        module, _loader(cfg, 3, 0), [(p, EvalSuite(perception=False)) for p in grid], progress=False
    )
    for p, result in zip(grid, joint, strict=True):
        alone = evaluate(module, _loader(cfg, 3, 0), EvalSuite(perception=False), p, progress=False)
        for name in alone.metrics:
            assert not _same(alone.metrics[name], result.metrics[name]), (p, name)
    assert joint[0].metrics[MODEL]["all/l2_stp3_avg"] != joint[1].metrics[MODEL]["all/l2_stp3_avg"]


def test_per_sample_scores_average_to_the_suites_metrics(setup):
    cfg, module, dm = setup
    suite = EvalSuite(perception=False)
    res = evaluate(module, _loader(cfg, 3, 0), suite, progress=False, per_sample=True)
    assert set(res.scores) == {MODEL, "const_vel"}
    for name, scores in res.scores.items():
        n = len(dm.datasets["test"])
        assert all(v.shape == (n,) for v in scores.values()) and scores["in_all"].all()
        for subset in ("all", "turning", "straight"):
            where = scores[f"in_{subset}"]
            for key, metric, scale in (("l2", "l2_stp3_3s", 1.0), ("col_rate", "col_box_3s", 100.0)):
                values = scores[key][where & np.isfinite(scores[key])]
                mean = scale * values.mean() if values.size else math.nan
                expected = res.metrics[name][f"{subset}/{metric}"]
                np.testing.assert_allclose(mean, expected, rtol=1e-5, atol=1e-9, equal_nan=True)
        assert np.isfinite(scores["l2"]).sum() == res.metrics[name]["all/n"] > 0
    assert evaluate(module, _loader(cfg, 3, 0), suite, progress=False).scores == {}
