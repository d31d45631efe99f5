"""PDM-Closed's proposals: an IDM along each path for each target speed, behind the nearest box
in the path's driving corridor (tuplan_garage's ``PDMGenerator`` and ``BatchIDMPolicy``).

Leaders (``PDMGenerator._update_leading_agents``): at each step, the forecast boxes that overlap
the path's corridor (ego width, up to the corridor length ahead) and whose centre lies ahead of
the ego's; the nearest one leads, at its velocity projected onto the path. Here the corridor test
and the gap are measured in the centerline's Frenet frame: a box is in the corridor of the path
at lateral offset o when its extent across the centerline at its centre's projection,
``|d - o| <= ego_width / 2 + half extent``, reaches the corridor (exact on straight paths), and its
gap is the station of its near end minus the ego's front (tuplan_garage: the polygon distance
between the ego's and the agent's boxes). The leader is updated every step (tuplan_garage: every
other step).

Target speeds: tuplan_garage takes fractions of the current lane's speed limit, which nuPlan's maps
lower on turning connectors. The procedural maps hold no limits, so the limit along each path is
one speed limit lowered by the procedural world's speed envelope of curves (the expert's and the
traffic's), and each proposal's target follows it along its path (:func:`speed_limits`).

IDM (``BatchIDMPolicy.propagate``): ``a = a_max (1 - (v / v0)^delta - (s* / max(s, s0))^2)``,
``s* = s0 + v T + v (v - v_lead) / (2 sqrt(a_max b))``, clipped to ``[-b, a_max]``, forward Euler
(position with the old speed). Differences: the dynamic term of ``s*`` is clamped at 0 as in
Treiber's IDM (a much faster leader otherwise brakes the follower), the speed is kept >= 0 (the
ego does not reverse), and without a leader the road is free (tuplan_garage: the path's end is a
standing leader; these paths are extended past the route's end).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.frames import wrap_angle
from ntt.scenario.procedural.paths import make_paths, speed_envelope
from ntt.sim.pdm_config import PDMClosedConfig
from ntt.sim.pdm_forecast import Forecast
from ntt.sim.pdm_paths import frenet


@dataclass
class BoxFrenet:
    """The forecast boxes of R routes in the frame of each route's centerline, (R, A, T): s the
    station of the centre (m), d its lateral offset (m, left positive), ext_s / ext_d the box's
    half extents along / across the centerline there (m), v_along its speed along it (m/s)."""

    s: np.ndarray
    d: np.ndarray
    ext_s: np.ndarray
    ext_d: np.ndarray
    v_along: np.ndarray


def _per_step(x: np.ndarray, moving: np.ndarray, num_steps: int) -> np.ndarray:
    """Values (N, ...) of the moving boxes' steps, then of the standing boxes' one point, as
    (A, T, ...)."""
    split = int(moving.sum()) * num_steps
    full = np.empty((len(moving), num_steps, *x.shape[1:]))
    full[moving] = x[:split].reshape(-1, num_steps, *x.shape[1:])
    full[~moving] = x[split:, None]
    return full


def box_frenet(fc: Forecast, centers: np.ndarray, cum: np.ndarray) -> BoxFrenet:
    """``fc``'s boxes against the centerlines ``centers`` (R, M, 2) with arc lengths ``cum`` (R, M)."""
    num_routes, num_agents, num_steps = fc.xy.shape[:3]
    out = BoxFrenet(*(np.zeros((num_routes, num_agents, num_steps)) for _ in range(5)))
    for r in range(num_routes):
        moving = fc.speed[r] > 0  # a standing box is projected once
        points = np.concatenate([fc.xy[r, moving].reshape(-1, 2), fc.xy[r, ~moving, 0]])
        f = frenet(points, centers[r], cum[r])
        s_r, d_r, tan = (_per_step(x, moving, num_steps) for x in (f.s, f.d, f.tangent))
        rel = wrap_angle(fc.yaw[r][:, None] - np.arctan2(tan[..., 1], tan[..., 0]))
        c, sn = np.abs(np.cos(rel)), np.abs(np.sin(rel))
        half_l, half_w = fc.length[r][:, None] / 2, fc.width[r][:, None] / 2
        out.s[r], out.d[r] = s_r, d_r
        out.ext_s[r], out.ext_d[r] = half_l * c + half_w * sn, half_l * sn + half_w * c
        out.v_along[r] = (fc.vel[r][:, None] * tan).sum(-1)
    return out


def corridor_boxes(
    bf: BoxFrenet,
    valid: np.ndarray,
    cum: np.ndarray,
    path_cum: np.ndarray,
    offsets: np.ndarray,
    half_width: float,
    reach: float,
    num_steps: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Over the first ``num_steps`` steps, the stations (R, K, A, T) m on each of the K paths
    (arc lengths ``path_cum`` (R, K, M), the centerline's ``cum`` (R, M) shifted by ``offsets``
    (K,)) of each box's centre and of its near end, and whether it is in the path's corridor
    (``half_width`` m, up to ``reach`` m ahead); ``valid`` (R, A) masks the boxes."""
    s, d = bf.s[..., :num_steps], bf.d[..., :num_steps]
    ext_s, ext_d = bf.ext_s[..., :num_steps], bf.ext_d[..., :num_steps]
    ok = valid[..., None] & (s - ext_s <= reach)
    in_corridor = (np.abs(d[:, None] - offsets[:, None, None]) <= half_width + ext_d[:, None]) & ok[:, None]

    def on_paths(station: np.ndarray) -> np.ndarray:  # centerline stations (R, A, T) -> (R, K, A, T)
        out = np.empty((len(station), len(offsets), *station.shape[1:]))
        for r in range(len(station)):
            inside = np.clip(station[r], 0.0, cum[r, -1])
            for k in range(len(offsets)):
                out[r, k] = np.interp(inside, cum[r], path_cum[r, k]) + station[r] - inside
        return out

    return on_paths(s), on_paths(s - ext_s), in_corridor


def speed_limits(paths: np.ndarray, cfg: PDMClosedConfig) -> tuple[np.ndarray, float]:
    """The speed limit (R, K, N) m/s along each path (R, K, M, 2) on a grid of spacing ds (m,
    returned): ``speed_limit``, lowered where the path curves so that the lateral acceleration stays
    within ``curve_lat_accel`` and braking ahead of a curve within ``curve_decel`` (the procedural
    world's speed envelope, :func:`ntt.scenario.procedural.paths.speed_envelope`)."""
    num_routes, num_paths = paths.shape[:2]
    grid = make_paths(list(paths.reshape(-1, *paths.shape[2:])))
    limit = speed_envelope(grid, np.full(len(grid.xy), cfg.speed_limit), cfg.curve_lat_accel, cfg.curve_decel)
    return limit.reshape(num_routes, num_paths, -1), grid.ds


def unroll_idm(
    cfg: PDMClosedConfig,
    limit: np.ndarray,
    ds: float,
    speed: np.ndarray,
    centre: np.ndarray,
    near: np.ndarray,
    in_corridor: np.ndarray,
    v_along: np.ndarray,
    ego_length: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Stations s (R, K, F, T) m along each path and speeds v (R, K, F, T) m/s of the K x F
    proposals of R routes, from station 0 at the current ``speed`` (R,), with F target speeds
    ``speed_limit_fractions`` x the path's speed ``limit`` (R, K, N) (grid spacing ``ds`` m, from
    :func:`speed_limits`) at the proposal's station; the boxes' path stations ``centre`` / ``near``
    (R, K, A, T), ``in_corridor`` (R, K, A, T) and speeds along the path ``v_along`` (R, A, T)
    from :func:`corridor_boxes` (see the module docstring)."""
    num_routes, num_paths, num_agents, num_steps = centre.shape
    fractions = np.asarray(cfg.speed_limit_fractions)  # (F,)
    shape = (num_routes, num_paths, len(fractions))
    s, v = np.zeros((*shape, num_steps)), np.zeros((*shape, num_steps))
    v[..., 0] = speed[:, None, None]
    lead_speed = np.broadcast_to(v_along[:, None, None], (*shape, num_agents, num_steps))
    comfort = 2.0 * np.sqrt(cfg.accel_max * cfg.decel_max)
    for t in range(1, num_steps):
        s0, v0 = s[..., t - 1], v[..., t - 1]
        cell = np.minimum((s0 / ds).astype(np.int64), limit.shape[-1] - 1)
        target = fractions * np.take_along_axis(limit, cell.reshape(num_routes, num_paths, -1), -1)
        ahead = in_corridor[:, :, None, :, t] & (centre[:, :, None, :, t] > s0[..., None])
        gap = np.where(ahead, near[:, :, None, :, t] - s0[..., None] - ego_length / 2, np.inf)
        j = gap.argmin(-1)[..., None]
        g = np.take_along_axis(gap, j, -1)[..., 0]
        v_lead = np.take_along_axis(lead_speed[..., t], j, -1)[..., 0]
        desired = cfg.min_gap + np.maximum(v0 * cfg.headway + v0 * (v0 - v_lead) / comfort, 0.0)
        ratio = np.where(np.isfinite(g), desired / np.maximum(g, cfg.min_gap), 0.0)
        accel = cfg.accel_max * (1.0 - (v0 / target) ** cfg.accel_exponent - ratio**2)
        accel = np.clip(accel, -cfg.decel_max, cfg.accel_max)
        s[..., t] = s0 + cfg.dt * v0
        v[..., t] = np.maximum(v0 + cfg.dt * accel, 0.0)
    return s, v


def relevant_boxes(
    bf: BoxFrenet, valid: np.ndarray, band: np.ndarray, behind: float, ahead: float
) -> np.ndarray:
    """(R, A) the boxes that at some step come within ``band`` (R,) m across the centerline and
    between ``behind`` m behind and ``ahead`` m ahead of the ego along it: the only ones the
    proposals can touch."""
    close = np.abs(bf.d) - bf.ext_d <= band[:, None, None]
    along = (bf.s + bf.ext_s >= -behind) & (bf.s - bf.ext_s <= ahead)
    return valid & (close & along).any(-1)
