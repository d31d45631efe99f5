"""Statistics of a built split, read straight from its shards (numpy only, no per-sample loop).

Per split: scenarios, samples, the fraction of turning samples and the command histogram
(**both LEAK: from the ground-truth future**; here they only describe the data), the fraction of
decision samples (from the route, the lane graph and the ego's past) and their mean number of
exits, agents and map elements per sample (mean / p50 / p95) and agents per sample of each class
(mean), the ego's motion at the key frames (from the ego status and the ego history: speed mean /
p50 / p90 / p95 / max and the share of stopped samples, below :data:`STOPPED_SPEED`;
acceleration over the last second of history; lateral acceleration speed x yaw rate), the lane
spacing at the ego (see :func:`lane_spacing`), the ego's side of the navigation path (see
:func:`nav_offset`: the road-level path runs along the road centre, so the ego keeps to the right
of it in right-hand traffic and to the left in left-hand traffic), the share of navigation paths
that end behind their start (x, ego frame: a path matched against the drive) and the
navigation-path error applied (mean |lateral bias|, |longitudinal shift|, RMS jitter, m).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from rich.table import Table

from ntt.data.shards import offsets_key, open_shard
from ntt.data.storage import read_manifest, verify_split
from ntt.frames import KEYFRAME_DT
from ntt.vocabulary import AGENT_CLASSES, CENTERLINE, COMMANDS

NAV_ERRORS = ("lateral_bias", "shift", "jitter")  # Sample.nav_error components (m)
STOPPED_SPEED = 0.5  # m/s: a sample whose ego speed is below this counts as stopped
ON_LANE = 1.0  # m: the ego is on the centerline nearest it laterally if that is this close ...
LANE_SPACING_MAX = 6.0  # ... and the nearest other one is a neighbouring lane if within this (m)
PARALLEL_DEG = 20.0  # a centerline counts where it crosses the ego's lateral axis within this of parallel
COUNT_KEYS = ("mean", "p50", "p95")  # of the agents / map elements per sample
SPEED_KEYS = ("mean", "p50", "p90", "p95", "max")
ACCEL_KEYS = ("min", "p5", "p95", "max")
LAT_ACCEL_KEYS = ("p95", "max")
SPACING_KEYS = ("p10", "p50", "p90")
NAV_OFFSET_KEYS = ("p10", "p50", "p90")


def split_stats(split_dir: str | Path, verify: bool = True) -> dict:
    """The statistics (a JSON-able dict) of the split at ``split_dir``."""
    split_dir = Path(split_dir)
    manifest = read_manifest(split_dir)
    if verify:
        verify_split(split_dir, manifest)
    shards = [open_shard(split_dir / s["file"], manifest["keys"]) for s in manifest["shards"]]

    def column(key: str) -> np.ndarray:
        return np.concatenate([s[key] for s in shards]) if shards else np.zeros(0)

    def counts(group: str) -> np.ndarray:
        return np.concatenate([np.diff(s[offsets_key(group)]) for s in shards]) if shards else np.zeros(0)

    command = column("command")
    nav_error = column("nav_error").reshape(-1, len(NAV_ERRORS))
    status = column("ego_status").reshape(-1, 3)
    agent_class, n_agents = column("agent_class"), counts("agent")
    per_sample = np.repeat(np.arange(len(n_agents)), n_agents)
    spacing = [lane_spacing(s["map_points"], s["map_class"], s[offsets_key("map")]) for s in shards]
    spacing = np.concatenate(spacing) if shards else np.zeros(0)
    measured = spacing[np.isfinite(spacing)]
    nav = column("nav_path").reshape(len(status), -1, 2)
    history = column("ego_history").reshape(-1, 4, 3)
    real_history = column("ego_history_mask").reshape(-1, 4)[:, 1:].all(1)  # padded frames have no motion
    offset = nav_offset(nav)
    return {
        "split": manifest.get("split", split_dir.name),
        "scenarios": manifest["num_scenarios"],
        "samples": manifest["num_samples"],
        "turning_fraction": _mean(column("turning")),
        "decision_fraction": _mean(column("decision")),
        "exits_per_decision_sample": _mean(counts("exit")[column("decision").astype(bool)]),
        "commands": {name: int(np.sum(command == c)) for c, name in enumerate(COMMANDS)},
        "agents_per_sample": _summary(n_agents, COUNT_KEYS),
        "agents_per_class": {
            name: _mean(np.bincount(per_sample[agent_class == c], minlength=len(n_agents)))
            for c, name in enumerate(AGENT_CLASSES)
        },
        "map_elements_per_sample": _summary(counts("map"), COUNT_KEYS),
        "ego_speed": _summary(status[:, 0], SPEED_KEYS),
        "stopped_fraction": _mean(status[:, 0] < STOPPED_SPEED),
        "ego_accel": _summary(history_accel(history[real_history]), ACCEL_KEYS),
        "ego_lat_accel": _summary(np.abs(status[:, 0] * status[:, 2]), LAT_ACCEL_KEYS),
        "lane_spacing": {"measured": len(measured), **_summary(measured, SPACING_KEYS)},
        "nav_offset": _summary(offset, NAV_OFFSET_KEYS),
        "left_of_nav_fraction": _mean(offset > 0),
        "nav_backward_fraction": _mean(nav[:, -1, 0] < nav[:, 0, 0]) if len(nav) else None,
        "nav_error_mean_abs": {n: _mean(np.abs(nav_error[:, i])) for i, n in enumerate(NAV_ERRORS)},
        "skipped": len(manifest.get("skipped", [])),
    }


def history_accel(ego_history: np.ndarray) -> np.ndarray:
    """(N,) longitudinal acceleration (m/s^2) over the last second of ``ego_history`` (N, 4, 3):
    the difference of the mean speeds over t0 - 1 s .. t0 - 0.5 s and t0 - 0.5 s .. t0, over
    0.5 s (smoother than the ego status' 0.1 s differences, which real tracks make noisy)."""
    if len(ego_history) == 0:
        return np.zeros(0)
    step = np.linalg.norm(np.diff(ego_history[:, 1:, :2], axis=1), axis=-1) / KEYFRAME_DT  # (N, 2)
    return (step[:, 1] - step[:, 0]) / KEYFRAME_DT


def nav_offset(nav_path: np.ndarray) -> np.ndarray:
    """(N,) signed lateral offset (m, + = left) of the ego (the origin) from the line through the
    first segment of its navigation path ``nav_path`` (N, m + 1, 2) (ego frame): the ego's side of
    the road-level route. 0 where that segment has no length."""
    if len(nav_path) == 0:
        return np.zeros(0)
    a, d = nav_path[:, 0].astype(np.float64), (nav_path[:, 1] - nav_path[:, 0]).astype(np.float64)
    length = np.linalg.norm(d, axis=-1)
    cross = d[:, 0] * -a[:, 1] - d[:, 1] * -a[:, 0]  # d x (origin - a)
    return np.where(length > 0, cross / np.maximum(length, 1e-12), 0.0)


def lane_spacing(map_points: np.ndarray, map_class: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(N,) lateral distance (m) from the centerline the ego drives on to the nearest other
    centerline, both where they cross the ego's lateral axis (x = 0) within ``PARALLEL_DEG`` of
    parallel to it (either direction): the lane width where lanes adjoin. NaN where the ego is
    on no centerline (none within ``ON_LANE``) or the nearest other one is farther than
    ``LANE_SPACING_MAX`` (no neighbouring lane, a median). ``map_points`` (sum M, P, 2) and
    ``map_class`` (sum M,) as stored, ``offsets`` (N + 1,) the map group's offsets."""
    n = len(offsets) - 1
    out = np.full(n, np.nan)
    centre = np.asarray(map_class) == CENTERLINE
    owner = np.repeat(np.arange(n), np.diff(offsets))[centre]
    pts = np.asarray(map_points, dtype=np.float64)[centre]
    if len(pts) == 0:
        return out
    a, d = pts[:, :-1], np.diff(pts, axis=1)  # (C, P - 1, 2)
    crosses = (a[..., 0] <= 0.0) != (a[..., 0] + d[..., 0] <= 0.0)
    parallel = np.abs(d[..., 1]) <= np.tan(np.radians(PARALLEL_DEG)) * np.abs(d[..., 0])
    line, seg = np.nonzero(crosses & parallel)
    if len(line) == 0:
        return out
    y = a[line, seg, 1] - a[line, seg, 0] * d[line, seg, 1] / d[line, seg, 0]
    g = owner[line]
    order = np.lexsort((np.abs(y), g))
    first = np.unique(g[order], return_index=True)[1]
    ego_y = np.full(n, np.inf)
    ego_y[g[order][first]] = y[order][first]
    dist = np.abs(y - ego_y[g])
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, g, np.where(dist > ON_LANE, dist, np.inf))
    ok = (np.abs(ego_y) <= ON_LANE) & (nearest <= LANE_SPACING_MAX)
    out[ok] = nearest[ok]
    return out


def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if len(x) else None


def _summary(x: np.ndarray, keys: Sequence[str]) -> dict[str, float | None]:
    """``keys`` of x: "mean", "min", "max" or "p<percentile>" (None for an empty x)."""

    def one(k: str) -> float:
        if k in ("mean", "min", "max"):
            return float(getattr(np, k)(x))
        return float(np.percentile(x, float(k[1:])))

    return {k: one(k) if len(x) else None for k in keys}


def stats_rows(stats: Sequence[dict]) -> tuple[list[str], list[list[str]]]:
    """(header, rows): one row per statistic, one column per split, values formatted."""
    rows = []
    for label, get in (
        ("scenarios", lambda s: s["scenarios"]),
        ("samples", lambda s: s["samples"]),
        ("turning fraction (LEAK: GT future)", lambda s: s["turning_fraction"]),
        ("decision fraction", lambda s: s["decision_fraction"]),
        ("exits / decision sample", lambda s: s["exits_per_decision_sample"]),
        *[(f"command {n} (LEAK: GT future)", lambda s, n=n: s["commands"][n]) for n in COMMANDS],
        *[(f"agents / sample {k}", lambda s, k=k: s["agents_per_sample"][k]) for k in COUNT_KEYS],
        *[(f"{n}s / sample mean", lambda s, n=n: s["agents_per_class"][n]) for n in AGENT_CLASSES],
        *[(f"map elements / sample {k}", lambda s, k=k: s["map_elements_per_sample"][k]) for k in COUNT_KEYS],
        *[(f"ego speed {k} (m/s)", lambda s, k=k: s["ego_speed"][k]) for k in SPEED_KEYS],
        (f"stopped fraction (speed < {STOPPED_SPEED} m/s)", lambda s: s["stopped_fraction"]),
        *[(f"ego accel {k} (m/s^2, history)", lambda s, k=k: s["ego_accel"][k]) for k in ACCEL_KEYS],
        *[(f"ego lateral accel (speed x yaw rate) {k} (m/s^2)", lambda s, k=k: s["ego_lat_accel"][k])
          for k in LAT_ACCEL_KEYS],
        ("lane spacing at the ego: samples measured", lambda s: s["lane_spacing"]["measured"]),
        *[(f"lane spacing at the ego {k} (m)", lambda s, k=k: s["lane_spacing"][k]) for k in SPACING_KEYS],
        *[(f"ego offset from the nav path (left +) {k} (m)", lambda s, k=k: s["nav_offset"][k])
          for k in NAV_OFFSET_KEYS],
        ("ego left of the nav path (fraction)", lambda s: s["left_of_nav_fraction"]),
        ("nav path ending behind its start (fraction)", lambda s: s["nav_backward_fraction"]),
        *[(f"nav error |{n}| mean (m)", lambda s, n=n: s["nav_error_mean_abs"][n]) for n in NAV_ERRORS],
        ("skipped scenarios", lambda s: s["skipped"]),
    ):  # fmt: skip
        rows.append([label, *(_fmt(get(s)) for s in stats)])
    return ["statistic", *(s["split"] for s in stats)], rows


def stats_table(stats: Sequence[dict], title: str = "data set statistics") -> Table:
    header, rows = stats_rows(stats)
    table = Table(title=title)
    for i, h in enumerate(header):
        table.add_column(h, justify="left" if i == 0 else "right")
    for row in rows:
        table.add_row(*row)
    return table


def stats_markdown(stats: Sequence[dict]) -> str:
    header, rows = stats_rows(stats)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _fmt(v: float | int | None) -> str:
    if v is None:
        return "-"
    return str(v) if isinstance(v, int) else f"{v:.3f}"
