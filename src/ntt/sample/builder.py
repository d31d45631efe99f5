"""One training sample per key frame of a scenario (the Sample table of docs/architecture.md).

A key frame t0 is every ``keyframe_stride``-th step (``scn.meta``, default 5 steps of 0.1 s);
a sample is emitted for each t0 with 3 history key frames before it and a full 3 s future
inside the scenario. Every coordinate is in the ego frame at t0 (:mod:`ntt.frames`).

Randomness is reproducible: the navigation noise and worn markings come from
``(seed, scenario_index)`` (once per drive), the per-frame sensor effects from
``(seed, scenario_index, t0 step)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.data.errors import DataError
from ntt.data.scenario import EgoTrack, Scenario
from ntt.frames import FUTURE_FRAMES, HISTORY_FRAMES, KEYFRAME_DT, to_ego, wrap_angle, yaw_to_ego
from ntt.sample.config import SampleConfig
from ntt.sample.labels import command_from_future, turning_from_future
from ntt.sample.map_elements import Box, MapIndex, build_map_index, inside_box, map_elements
from ntt.sample.navigation import NavigationRoute, build_navigation_route, nav_path
from ntt.sample.raster import RasterGrid, StaticRaster, agent_layers, build_static_raster, static_layers

_NAV, _WORN, _SENSOR = range(3)  # rng streams


def _rng(seed: int, scenario_index: int, stream: int, *more: int) -> np.random.Generator:
    return np.random.default_rng([seed, scenario_index, stream, *more])


def ego_status(ego: EgoTrack, s: int, dt: float) -> np.ndarray:
    """**EGO STATUS: leaks the answer in open-loop evaluation** (ego status alone reaches
    competitive L2). (3,) speed (m/s, signed along the heading), acceleration (m/s^2), yaw
    rate (rad/s) at step ``s`` by backward finite differences of the track (steps s-2 .. s)."""

    def speed(t: int) -> float:
        return float((ego.xy[t] - ego.xy[t - 1]) @ np.array([np.cos(ego.yaw[t]), np.sin(ego.yaw[t])])) / dt

    yaw_rate = float(wrap_angle(ego.yaw[s] - ego.yaw[s - 1])) / dt
    return np.array([speed(s), (speed(s) - speed(s - 1)) / dt, yaw_rate], dtype=np.float32)


@dataclass
class ScenarioContext:
    """Per-scenario state, built once by :meth:`build` and shared by every key frame."""

    stride: int
    box: Box
    map_index: MapIndex
    nav: NavigationRoute
    static: StaticRaster
    grid: RasterGrid

    @classmethod
    def build(cls, scn: Scenario, cfg: SampleConfig, scenario_index: int, seed: int) -> ScenarioContext:
        file, scene = scn.meta.get("file"), scn.scenario_id
        stride = int(scn.meta.get("keyframe_stride", 5))
        if stride < 1 or abs(stride * scn.dt - KEYFRAME_DT) > 1e-6:
            raise DataError(f"keyframe_stride {stride} at dt {scn.dt} s is not {KEYFRAME_DT} s", file, scene)
        box: Box = (tuple(cfg.x_range), tuple(cfg.y_range))
        try:
            nav = build_navigation_route(scn.route, scn.map, cfg.nav, _rng(seed, scenario_index, _NAV))
        except ValueError as err:
            raise DataError(f"route: {err}", file, scene) from err
        reach = float(np.hypot(*np.abs(np.asarray(box)).max(1))) + cfg.raster.global_res
        rng = _rng(seed, scenario_index, _WORN)
        return cls(
            stride=stride,
            box=box,
            map_index=build_map_index(scn.map, cfg.map),
            nav=nav,
            static=build_static_raster(scn.map, scn.ego.xy, reach, cfg.raster, rng),
            grid=RasterGrid(box, cfg.raster.res),
        )

    def key_steps(self, num_steps: int) -> range:
        """t0 steps with full history (3 key frames before) and future (6 key frames after)."""
        k = self.stride
        return range((HISTORY_FRAMES - 1) * k, num_steps - FUTURE_FRAMES * k, k)


def _poses(scn: Scenario, steps: np.ndarray, origin: np.ndarray, yaw: float) -> np.ndarray:
    """Ego poses (len(steps), 3) x, y, yaw in the ego frame of (origin, yaw)."""
    xy = to_ego(scn.ego.xy[steps], origin, yaw)
    return np.concatenate([xy, yaw_to_ego(scn.ego.yaw[steps], yaw)[:, None]], axis=1).astype(np.float32)


def _agent_boxes(scn: Scenario, t: int, radius: float, origin: np.ndarray, yaw: float) -> tuple:
    """Agents valid at step t that are not the ego: indices (n,), boxes (n, 5) in the ego frame."""
    tr = scn.agents
    real = tr.valid[:, t] & (np.linalg.norm(tr.xy[:, t] - scn.ego.xy[t], axis=1) >= radius)
    idx = np.flatnonzero(real)
    xy = to_ego(tr.xy[idx, t], origin, yaw)
    boxes = np.column_stack([xy, tr.length[idx], tr.width[idx], yaw_to_ego(tr.yaw[idx, t], yaw)])
    return idx, boxes.reshape(-1, 5)


def _sample(
    scn: Scenario,
    ctx: ScenarioContext,
    cfg: SampleConfig,
    s: int,
    nav_at: int | None,
    rng: np.random.Generator,
    scenario_index: int,
) -> tuple[dict[str, np.ndarray], int]:
    """The sample at t0 = step ``s``; ``nav_at``: the last matched navigation point (None on the
    first frame); ``rng``: this frame's sensor effects. Returns the sample and the new match."""
    k, tr = ctx.stride, scn.agents
    origin, yaw = scn.ego.xy[s].astype(np.float64), float(scn.ego.yaw[s])
    hist = s + k * np.arange(1 - HISTORY_FRAMES, 1)
    fut = s + k * np.arange(1, FUTURE_FRAMES + 1)

    idx, boxes = _agent_boxes(scn, s, cfg.ego_duplicate_radius, origin, yaw)
    keep = inside_box(boxes[:, :2], ctx.box)  # agents whose centre is in the BEV range at t0
    idx, boxes = idx[keep], boxes[keep]
    fmask = tr.valid[idx][:, fut]
    fxy = to_ego(tr.xy[idx][:, fut], origin, yaw)
    future = np.concatenate([fxy, yaw_to_ego(tr.yaw[idx][:, fut], yaw)[..., None]], axis=-1)
    future[~fmask] = 0.0

    ego_future = _poses(scn, fut, origin, yaw)
    window = None if nav_at is None else int(np.ceil(cfg.nav.search_ahead / ctx.nav.spacing))
    path, nav_at = nav_path(ctx.nav, origin, yaw, cfg.nav.num_points, nav_at or 0, window)

    hist_boxes = [_agent_boxes(scn, int(h), cfg.ego_duplicate_radius, origin, yaw)[1] for h in hist]
    views = to_ego(scn.ego.xy[hist], origin, yaw)
    raster = np.concatenate(
        [
            static_layers(ctx.static, ctx.grid, origin, yaw),
            agent_layers(hist_boxes, views, ctx.grid, cfg.raster, rng),
        ]
    )
    points, classes = map_elements(ctx.map_index, origin, yaw, ctx.box, cfg.map)
    sample = {
        "map_points": points,
        "map_class": classes,
        "agent_box": boxes.astype(np.float32),
        "agent_vel": to_ego(tr.vel[idx, s], np.zeros(2), yaw).reshape(-1, 2).astype(np.float32),
        "agent_class": tr.cls[idx].astype(np.int64),
        "agent_future": future.reshape(-1, FUTURE_FRAMES, 3).astype(np.float32),
        "agent_future_mask": fmask.reshape(-1, FUTURE_FRAMES).astype(bool),
        "ego_history": _poses(scn, hist, origin, yaw),
        "ego_future": ego_future,
        "ego_future_mask": fut < scn.num_steps,
        "ego_status": ego_status(scn.ego, s, scn.dt),  # EGO STATUS: leaks the answer (open loop)
        "command": np.array(command_from_future(ego_future), dtype=np.int64),  # LEAK: GT future
        "turning": np.array(turning_from_future(ego_future), dtype=bool),  # LEAK: GT future
        "nav_path": path,
        "nav_error": ctx.nav.error.astype(np.float32),
        "raster": raster,
        "ego_size": np.array([scn.ego.length, scn.ego.width], dtype=np.float32),
        "meta": np.array([scenario_index, s], dtype=np.int64),
    }
    return sample, nav_at


def build_samples(
    scn: Scenario, cfg: SampleConfig, scenario_index: int = 0, seed: int = 0
) -> list[dict[str, np.ndarray]]:
    """Every sample of a scenario, in key-frame order (see the module docstring).

    ``meta`` holds (scenario_index, t0 step index into the scenario). Raises DataError for a
    scenario the builder cannot use (key-frame stride, route), ValueError for negative seeds."""
    if seed < 0 or scenario_index < 0:
        raise ValueError(f"seed and scenario_index must be >= 0, got {seed}, {scenario_index}")
    ctx = ScenarioContext.build(scn, cfg, scenario_index, seed)
    samples, nav_at = [], None
    for s in ctx.key_steps(scn.num_steps):
        rng = _rng(seed, scenario_index, _SENSOR, s)
        sample, nav_at = _sample(scn, ctx, cfg, s, nav_at, rng, scenario_index)
        samples.append(sample)
    return samples
