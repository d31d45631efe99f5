"""One training sample per key frame of a scenario (the Sample table of docs/architecture.md).

A key frame t0 is every ``keyframe_stride``-th step (``scn.meta``, default 5 steps of 0.1 s);
a sample is emitted for each t0 with 3 history key frames before it and a full 3 s future
inside the scenario. With ``SampleConfig.pad_history`` (the VAD protocol on nuScenes) the t0
start at the scenario's first step instead: a history frame before it is that first step (the
ego pose, the agents' raster frame), and ``ego_history_mask`` marks the frames that are real.
Every coordinate is in the ego frame at t0 (:mod:`ntt.frames`).

Randomness is reproducible: the navigation noise and worn markings come from
``(seed, scenario_index)`` (once per drive), the per-frame sensor effects from
``(seed, scenario_index, t0 step)`` and the camera images' noise (``SampleConfig.cameras``, off by
default; :mod:`ntt.sample.cameras`) from a stream of their own, so that they change no other key.

Speed: the per-scenario work (dense map, static raster, navigation route, the route's junctions
and, once a key frame needs them, their exits: :mod:`ntt.sample.decision`) is done once; the
key frames of a scenario are then computed together, each stage one numpy pass over all of
them (map elements, raster layers, agents), with the same floating-point operations as frame
by frame (``tests/test_sample_*.py`` check the batched stages against the one-frame ones).
Time it with ``scripts/profile_sample_builder.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.frames import FUTURE_FRAMES, HISTORY_FRAMES, KEYFRAME_DT, wrap_angle
from ntt.sample.cameras import camera_geometry, camera_keys
from ntt.sample.config import SampleConfig
from ntt.sample.decision import DecisionContext, route_positions
from ntt.sample.labels import command_from_future, turning_from_future
from ntt.sample.map_elements import Box, MapIndex, build_map_index, inside_box, map_elements_frames
from ntt.sample.navigation import NavigationRoute, build_navigation_route, nav_path
from ntt.sample.polylines import to_ego_rows
from ntt.sample.raster import RasterGrid, agent_layers_frames
from ntt.sample.static_raster import StaticRaster, build_static_raster, static_layers_frames
from ntt.scenario.errors import DataError
from ntt.scenario.schema import EgoTrack, Scenario
from ntt.vocabulary import ROUTE_SOURCES

_NAV, _WORN, _SENSOR, _CAMERA = range(4)  # rng streams


def _rng(seed: int, scenario_index: int, stream: int, *more: int) -> np.random.Generator:
    return np.random.default_rng([seed, scenario_index, stream, *more])


def _speed(ego: EgoTrack, t: int, dt: float) -> float:
    """The backward difference of the positions at step t >= 1 along the heading at t (m/s)."""
    return float((ego.xy[t] - ego.xy[t - 1]) @ np.array([np.cos(ego.yaw[t]), np.sin(ego.yaw[t])])) / dt


def _yaw_rate(ego: EgoTrack, t: int, dt: float) -> float:
    """The backward difference of the yaw at step t >= 1 (rad/s)."""
    return float(wrap_angle(ego.yaw[t] - ego.yaw[t - 1])) / dt


def ego_status(ego: EgoTrack, s: int, dt: float, window_s: float = 0.0) -> np.ndarray:
    """**EGO STATUS: leaks the answer in open-loop evaluation** (ego status alone reaches
    competitive L2). (3,) speed (m/s, signed along the heading at ``s``), acceleration (m/s^2,
    along the heading), yaw rate (rad/s) at step ``s``, estimated from the poses of the steps
    up to ``s`` (a source's measured status replaces it: ``EgoTrack.status``).

    ``window_s`` > 0: the first and second derivatives at ``s`` of a least-squares quadratic fit,
    per coordinate, to the track's positions (and a fit to its unwrapped yaw) over the steps
    ``s - w .. s``, w = round(window_s / dt) (at least 2, at most ``s``): exact on a track of
    constant acceleration and turn rate, and far less noisy than differences of logged poses.
    ``window_s`` = 0: backward finite differences of the steps s-2 .. s.

    At s < 2 (the first steps of a scenario, key frames of ``SampleConfig.pad_history``) both
    use what exists: at s = 1 the one-step differences (speed, yaw rate; acceleration 0), at
    s = 0 zeros (no past: the padded history shows the ego standing there too)."""
    if s == 0:
        return np.zeros(3, dtype=np.float32)
    if s == 1:
        return np.array([_speed(ego, 1, dt), 0.0, _yaw_rate(ego, 1, dt)], dtype=np.float32)
    if window_s <= 0:
        speed = _speed(ego, s, dt)
        return np.array(
            [speed, (speed - _speed(ego, s - 1, dt)) / dt, _yaw_rate(ego, s, dt)], dtype=np.float32
        )
    w = min(max(round(window_s / dt), 2), s)
    heading = np.array([np.cos(ego.yaw[s]), np.sin(ego.yaw[s])])
    t = np.arange(-w, 1) * dt
    design = np.stack([np.ones_like(t), t, 0.5 * t**2], axis=1)  # p(t) = p0 + v t + a t^2 / 2
    values = np.concatenate([ego.xy[s - w : s + 1], np.unwrap(ego.yaw[s - w : s + 1])[:, None]], axis=1)
    coef = np.linalg.lstsq(design, values, rcond=None)[0]  # (3, 3): rows p0, v, a; columns x, y, yaw
    return np.array([coef[1, :2] @ heading, coef[2, :2] @ heading, coef[1, 2]], dtype=np.float32)


@dataclass
class ScenarioContext:
    """Per-scenario state, built once by :meth:`build` and shared by every key frame.

    real (A, T) bool: agent valid at the step and not the ego itself (farther than
    ``ego_duplicate_radius`` from the ego centre); reach (A,): an agent farther than this from
    the ego centre cannot touch the BEV range (half its diagonal plus the agent's bounding
    radius, plus 1 m of slack); decision: the route's junctions and their exits."""

    stride: int
    box: Box
    map_index: MapIndex
    nav: NavigationRoute
    static: StaticRaster
    grid: RasterGrid
    real: np.ndarray
    reach: np.ndarray
    decision: DecisionContext

    @classmethod
    def build(
        cls, scn: Scenario, cfg: SampleConfig, scenario_index: int, seed: int, cover_margin: float = 0.0
    ) -> ScenarioContext:
        """``cover_margin`` (m): the static raster covers this much more around the ego's track
        than the BEV range needs (the closed-loop simulator's ego leaves its logged track), plus
        what the cameras' ground reaches beyond the BEV range where they are enabled; the cells
        both cover hold the same values."""
        file, scene = scn.meta.get("file"), scn.scenario_id
        stride = int(scn.meta.get("keyframe_stride", 5))
        if stride < 1 or abs(stride * scn.dt - KEYFRAME_DT) > 1e-6:
            raise DataError(f"keyframe_stride {stride} at dt {scn.dt} s is not {KEYFRAME_DT} s", file, scene)
        box: Box = (tuple(cfg.x_range), tuple(cfg.y_range))
        try:
            nav = build_navigation_route(scn.route, scn.map, cfg.nav, _rng(seed, scenario_index, _NAV))
        except ValueError as err:
            raise DataError(f"route: {err}", file, scene) from err
        half_diagonal = float(np.hypot(*np.abs(np.asarray(box)).max(1)))
        if cfg.cameras.enabled:  # the cameras see the ground farther than the BEV range reaches
            cover_margin += max(camera_geometry(cfg.cameras).reach - half_diagonal, 0.0)
        rng = _rng(seed, scenario_index, _WORN)
        tr = scn.agents
        real = tr.valid & (np.linalg.norm(tr.xy - scn.ego.xy[None], axis=2) >= cfg.ego_duplicate_radius)
        return cls(
            stride=stride,
            box=box,
            map_index=build_map_index(scn.map, cfg.map),
            nav=nav,
            static=build_static_raster(
                scn.map, scn.ego.xy, half_diagonal + cfg.raster.global_res + cover_margin, cfg.raster, rng
            ),
            grid=RasterGrid(box, cfg.raster.res),
            real=real,
            reach=half_diagonal + np.hypot(tr.length, tr.width) / 2 + 1.0,
            decision=DecisionContext.build(
                scn, nav, cfg.nav, cfg.decision, lambda: _rng(seed, scenario_index, _NAV)
            ),
        )

    def key_steps(self, num_steps: int, pad_history: bool = False) -> range:
        """t0 steps with a full future (6 key frames after) and a full history (3 key frames
        before), or, ``pad_history``, from the first step on (see the module docstring)."""
        k = self.stride
        return range(0 if pad_history else (HISTORY_FRAMES - 1) * k, num_steps - FUTURE_FRAMES * k, k)


def _at_steps(a: np.ndarray, agents: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """``a[agents, steps]`` of a per-agent, per-step track array a (A, T, ...), as flat takes."""
    flat = a.reshape(a.shape[0] * a.shape[1], *a.shape[2:])
    return flat.take(np.asarray(agents) * a.shape[1] + steps, axis=0)


def _yaw_rows(yaw: np.ndarray, ego_yaw: np.ndarray) -> np.ndarray:
    """:func:`ntt.frames.yaw_to_ego` of yaws (n,), each against its own ego yaw (n,) (a python
    float there: computed in the track's precision)."""
    yaw = np.asarray(yaw)
    return wrap_angle(yaw - ego_yaw.astype(np.result_type(yaw.dtype, 0.0)))


def samples_at(
    scn: Scenario,
    ctx: ScenarioContext,
    cfg: SampleConfig,
    steps: np.ndarray,
    scenario_index: int,
    seed: int,
    nav_at: int | None = None,
) -> tuple[list[dict[str, np.ndarray]], int | None]:
    """The samples at t0 = ``steps`` (S,), every key frame computed in one numpy pass where
    the frames do not depend on each other (the navigation match does: frame after frame), and
    the navigation route point the last one's path starts at. ``nav_at``: that point of an
    earlier key frame, where the search for the first one starts (None: the whole route)."""
    k, tr, S, H = ctx.stride, scn.agents, len(steps), HISTORY_FRAMES
    origins = scn.ego.xy[steps].astype(np.float64)
    yaws = [float(y) for y in scn.ego.yaw[steps]]
    cs, sn, ego_yaw = np.array([np.cos(y) for y in yaws]), np.array([np.sin(y) for y in yaws]), np.array(yaws)
    hist = steps[:, None] + k * np.arange(1 - H, 1)  # (S, 4)
    hist_mask = hist >= 0  # (S, 4): False for a frame before the scenario's start, padded with step 0
    hist = np.maximum(hist, 0)
    fut = steps[:, None] + k * np.arange(1, FUTURE_FRAMES + 1)  # (S, 6)
    frames = np.concatenate([hist, fut], axis=1)
    of = np.repeat(np.arange(S), frames.shape[1])
    ego_xy = to_ego_rows(scn.ego.xy[frames.ravel()], origins[of], cs[of], sn[of])
    poses = np.concatenate([ego_xy, _yaw_rows(scn.ego.yaw[frames.ravel()], ego_yaw[of])[:, None]], axis=1)
    poses, views = poses.astype(np.float32).reshape(S, -1, 3), ego_xy.reshape(S, -1, 2)[:, :H].reshape(-1, 2)

    # real agent boxes (n, 5) of the history frames (S * 4, sample after sample) that may touch
    # the range, in the t0 ego frame (the raster ignores the others, the t0 agents are inside it)
    frame, agent = np.nonzero(ctx.real[:, hist.ravel()].T)
    at, of = hist.ravel()[frame], frame // H
    # each history frame is drawn in the t0 ego frame (motion_compensated: the ego's own motion is
    # removed, as odometry would) or in the ego frame of its own step (the sensor's view then:
    # static scenery moves across the frames by the ego's motion)
    if cfg.raster.motion_compensated:
        view_xy, view_c, view_s, view_yaw = origins[of], cs[of], sn[of], ego_yaw[of]
    else:
        view_yaw = scn.ego.yaw[at].astype(np.float64)
        view_xy, view_c, view_s = scn.ego.xy[at].astype(np.float64), np.cos(view_yaw), np.sin(view_yaw)
        views = np.zeros_like(views)
    xy = _at_steps(tr.xy, agent, at)
    near = np.flatnonzero(np.hypot(xy[:, 0] - view_xy[:, 0], xy[:, 1] - view_xy[:, 1]) <= ctx.reach[agent])
    frame, agent, at, of, xy = frame[near], agent[near], at[near], of[near], xy[near]
    view_xy, view_c, view_s, view_yaw = view_xy[near], view_c[near], view_s[near], view_yaw[near]
    boxes = np.column_stack(
        [
            to_ego_rows(xy, view_xy, view_c, view_s),
            tr.length[agent],
            tr.width[agent],
            _yaw_rows(_at_steps(tr.yaw, agent, at), view_yaw),
        ]
    )
    rngs = [_rng(seed, scenario_index, _SENSOR, int(s)) for s in steps]
    agents = agent_layers_frames(boxes, frame, views, ctx.grid, cfg.raster, rngs).reshape(
        S, H, *ctx.grid.shape
    )
    if not hist_mask.all():  # a padded frame: a copy of the sample's first real one (step 0, same noise)
        agents = agents[np.arange(S)[:, None], np.maximum(np.arange(H), hist_mask.argmax(1)[:, None])]
    static = static_layers_frames(ctx.static, ctx.grid, origins, yaws)
    maps = map_elements_frames(ctx.map_index, origins, yaws, ctx.box, cfg.map)

    now = np.flatnonzero(frame % H == H - 1)
    now = now[inside_box(boxes[now, :2], ctx.box)]  # agents whose centre is in the BEV range at t0
    idx, of = agent[now], of[now]
    fsteps = fut[of].ravel()
    fof = np.repeat(of, FUTURE_FRAMES)
    fagent = np.repeat(idx, FUTURE_FRAMES)
    fmask = _at_steps(tr.valid, fagent, fsteps).reshape(-1, FUTURE_FRAMES).astype(bool)
    fxy = to_ego_rows(_at_steps(tr.xy, fagent, fsteps), origins[fof], cs[fof], sn[fof])
    future = np.concatenate(
        [fxy, _yaw_rows(_at_steps(tr.yaw, fagent, fsteps), ego_yaw[fof])[:, None]], axis=1
    )
    future = future.reshape(-1, FUTURE_FRAMES, 3)
    future[~fmask] = 0.0
    vel = to_ego_rows(_at_steps(tr.vel, idx, steps[of]), np.zeros(2), cs[of], sn[of]).astype(np.float32)
    t0_boxes, future, agent_cls = (
        boxes[now].astype(np.float32),
        future.astype(np.float32),
        tr.cls[idx].astype(np.int64),
    )
    split = np.searchsorted(of, np.arange(S + 1))

    samples = []
    window = int(np.ceil(cfg.nav.search_ahead / ctx.nav.spacing))
    dec = ctx.decision
    route_s = route_positions(dec.poly, origins, ego_yaw) if dec.junctions else np.zeros(S)  # (S,) m
    route_source = np.array(ROUTE_SOURCES.index(scn.route.source), dtype=np.int64)
    measured = None if scn.ego.status is None else scn.ego.status[steps].astype(np.float32)  # (S, 3)
    cameras = camera_geometry(cfg.cameras) if cfg.cameras.enabled else None
    for n, s in enumerate(steps.tolist()):
        origin, a, b = origins[n], split[n], split[n + 1]
        path, nav_at = nav_path(
            ctx.nav, origin, yaws[n], cfg.nav.num_points, nav_at or 0, None if nav_at is None else window
        )
        ego_future = poses[n, H:]
        # EGO STATUS: leaks the answer (open loop); the source's measured one, else estimated from the poses
        status = measured[n] if measured is not None else ego_status(scn.ego, s, scn.dt, cfg.status_window_s)
        junction = dec.next_junction(float(route_s[n]), float(status[0]), poses[n, :H, 2])
        samples.append(
            {
                "map_points": maps[n][0],
                "map_class": maps[n][1],
                "agent_box": t0_boxes[a:b],
                "agent_vel": vel[a:b],
                "agent_class": agent_cls[a:b],
                "agent_future": future[a:b],
                "agent_future_mask": fmask[a:b],
                "ego_history": poses[n, :H],
                "ego_history_mask": hist_mask[n],
                "ego_future": ego_future,
                "ego_future_mask": fut[n] < scn.num_steps,
                "ego_status": status,  # EGO STATUS: leaks the answer (open loop)
                "command": np.array(command_from_future(ego_future), dtype=np.int64),  # LEAK: GT future
                "turning": np.array(turning_from_future(ego_future), dtype=bool),  # LEAK: GT future
                "nav_path": path,
                "nav_error": ctx.nav.error.astype(np.float32),
                "route_source": route_source,
                "raster": np.concatenate([static[n], agents[n]]),
                "ego_size": np.array([scn.ego.length, scn.ego.width], dtype=np.float32),
                "meta": np.array([scenario_index, s], dtype=np.int64),
                # decision keys: route, lane graph and ego past only (ScenarioNet: route = logged drive)
                **dec.sample_keys(junction, origin, yaws[n], path, nav_at),
            }
        )
        if cameras is not None:
            rng = _rng(seed, scenario_index, _CAMERA, s)
            boxes, cls = t0_boxes[a:b], agent_cls[a:b]
            samples[-1].update(
                camera_keys(cameras, ctx.static, origin, yaws[n], boxes, cls, cfg.cameras, rng)
            )
    return samples, nav_at


def build_samples(
    scn: Scenario, cfg: SampleConfig, scenario_index: int = 0, seed: int = 0
) -> list[dict[str, np.ndarray]]:
    """Every sample of a scenario, in key-frame order (see the module docstring).

    ``ego_history`` (4, 3) holds the ego poses of the history key frames t0 - 1.5 s .. t0,
    ``ego_history_mask`` (4,) bool True where that frame is a real step of the scenario (False:
    before its start, padded with its first step; only with ``cfg.pad_history``); ``meta``
    holds (scenario_index, t0 step index into the scenario). Raises DataError for a scenario
    the builder cannot use (key-frame stride, route), ValueError for negative seeds."""
    if seed < 0 or scenario_index < 0:
        raise ValueError(f"seed and scenario_index must be >= 0, got {seed}, {scenario_index}")
    ctx = ScenarioContext.build(scn, cfg, scenario_index, seed)
    steps = np.asarray(ctx.key_steps(scn.num_steps, cfg.pad_history), dtype=np.int64)
    return samples_at(scn, ctx, cfg, steps, scenario_index, seed)[0] if len(steps) else []
