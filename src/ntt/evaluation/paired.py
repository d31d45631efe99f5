"""Paired differences between two planners on the same samples, with bootstrap confidence intervals.

Two planners A and B evaluated on the same N test samples (A over S_a training seeds, B over S_b)
give per-sample scores ``a`` (S_a, N) and ``b`` (S_b, N) (:func:`ntt.metrics.per_sample.sample_scores`:
L2 up to 3 s, box collision rate up to 3 s). The difference is

    d = mean_i( mean_s a[s, i] - mean_s b[s, i] )       over the samples i every run scored

and its confidence interval is the percentile interval of d over bootstrap resamples that draw,
each, N samples with replacement (the same draw for A and B: the comparison is paired, so the
variation between samples that both planners share cancels) and S_a seeds of A and S_b seeds of
B with replacement, independently (seed s of A and seed s of B are separate trainings; pairing
them by index would be arbitrary). An interval that excludes 0 says the difference holds for
these samples and seeds at that level; one seed per planner leaves the seed-to-seed variation
out of the interval.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PairedDifference:
    """mean A - B, its ``level`` percentile interval [low, high], the samples and seeds used."""

    mean: float
    low: float
    high: float
    level: float
    samples: int
    seeds: tuple[int, int]

    @property
    def excludes_zero(self) -> bool:
        """Whether the interval lies on one side of 0 (the sign of the difference holds)."""
        return self.low > 0.0 or self.high < 0.0

    def text(self, digits: int = 3) -> str:
        """e.g. ``-0.120 [-0.180, -0.060]``."""
        return f"{self.mean:+.{digits}f} [{self.low:+.{digits}f}, {self.high:+.{digits}f}]"


def paired_bootstrap(
    a: np.ndarray,
    b: np.ndarray,
    num_resamples: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> PairedDifference:
    """The paired difference of ``a`` (S_a, N) and ``b`` (S_b, N) (or (N,) for one seed) with its
    bootstrap interval (module docstring). NaN marks a sample a run did not score; a sample counts
    only where every run of both planners scored it. ValueError when the sample counts differ or
    no sample is left."""
    a, b = np.atleast_2d(np.asarray(a, dtype=np.float64)), np.atleast_2d(np.asarray(b, dtype=np.float64))
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"paired scores need the same samples: got shapes {a.shape} and {b.shape}")
    if not 0.0 < level < 1.0 or num_resamples < 1:
        raise ValueError(f"need 0 < level < 1 and num_resamples >= 1, got {level}, {num_resamples}")
    keep = np.isfinite(a).all(axis=0) & np.isfinite(b).all(axis=0)
    a, b = a[:, keep], b[:, keep]
    n = a.shape[1]
    if n == 0:
        raise ValueError("paired_bootstrap: no sample was scored by every run of both planners")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(num_resamples, n))
    seeds_a = rng.integers(0, a.shape[0], size=(num_resamples, a.shape[0]))
    seeds_b = rng.integers(0, b.shape[0], size=(num_resamples, b.shape[0]))

    def resampled_means(x: np.ndarray, seeds: np.ndarray) -> np.ndarray:
        """(R,) mean over each resample's seeds and samples of x (S, N)."""
        per_seed = x[:, idx]  # (S, R, N)
        return np.take_along_axis(per_seed.mean(axis=2).T, seeds, axis=1).mean(axis=1)

    d = resampled_means(a, seeds_a) - resampled_means(b, seeds_b)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(d, [tail, 100.0 - tail])
    return PairedDifference(
        mean=float(a.mean() - b.mean()),
        low=float(low),
        high=float(high),
        level=level,
        samples=n,
        seeds=(a.shape[0], b.shape[0]),
    )


def _in_subset(
    runs: Sequence[Mapping[str, Sequence[float]]], key: str, score: str, scale: float
) -> np.ndarray:
    """(S, N): each run's ``score`` times ``scale``, NaN outside the subset ``key`` (``in_<subset>``)."""
    rows = [np.where(np.asarray(r[key], bool), np.asarray(r[score], float), np.nan) for r in runs]
    return scale * np.stack(rows)


SCORE_LABELS = {"l2": ("L2 up to 3 s (m)", 1.0), "col_rate": ("box collision up to 3 s (%)", 100.0)}


def paired_table(
    runs: Mapping[str, Sequence[Mapping[str, Sequence[float]]]],
    comparisons: Sequence[tuple[str, str, str, str]],
    num_resamples: int = 2000,
    level: float = 0.95,
) -> str:
    """A Markdown table of paired differences A - B (:func:`paired_bootstrap`).

    runs: planner -> its runs (one per seed), each the per-sample scores of
        :func:`ntt.evaluation.runner.evaluate` (``per_sample=True``): ``l2``, ``col_rate``,
        ``in_<subset>``, lists over the same samples in the same order for every run.
    comparisons: rows (A, B, subset, score) with score a key of :data:`SCORE_LABELS`; a row whose
        planner, subset or scores are missing says so instead of a number.
    """
    head = (
        f"| A - B | subset | score | difference [{100 * level:.0f} % CI] | samples | seeds A, B | verdict |\n"
    )
    lines = [head, "|---|---|---|---|---|---|---|\n"]
    for a, b, subset, score in comparisons:
        label, scale = SCORE_LABELS[score]
        name = f"{a} - {b}"
        have = [r for p in (a, b) for r in runs.get(p, [])]
        if not runs.get(a) or not runs.get(b) or any(not r or score not in r for r in have):
            lines.append(f"| {name} | {subset} | {label} | no per-sample scores | - | - | - |\n")
            continue
        key = f"in_{subset}"
        if any(key not in r for r in have):
            lines.append(f"| {name} | {subset} | {label} | subset not scored | - | - | - |\n")
            continue
        try:
            d = paired_bootstrap(
                *(_in_subset(runs[p], key, score, scale) for p in (a, b)), num_resamples, level
            )
        except ValueError as err:
            lines.append(f"| {name} | {subset} | {label} | {err} | - | - | - |\n")
            continue
        verdict = (f"{a} lower" if d.mean < 0 else f"{b} lower") if d.excludes_zero else "no difference shown"
        seeds = f"{d.seeds[0]}, {d.seeds[1]}"
        lines.append(f"| {name} | {subset} | {label} | {d.text()} | {d.samples} | {seeds} | {verdict} |\n")
    return "".join(lines)
