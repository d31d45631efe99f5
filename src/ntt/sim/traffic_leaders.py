"""The leaders of reactive vehicles: the boxes in the corridor ahead along each vehicle's logged
path, and the IDM interaction acceleration they ask for.

A vehicle's corridor runs along its path from its box centre (so that a box cutting in beside its
front half counts, as in nuPlan, whose path-to-go starts at the agent's progress) for half its
length plus the look-ahead ``lookahead_min + s*(v, 0)`` (the IDM desired gap to a standing leader
at its speed: a standing box comes into view before the IDM would brake for it), and is the
vehicle's width plus ``corridor_margin`` on either side wide. It is cut into ``corridor_samples``
rectangles, each along the path's local tangent; a box is in the corridor where it overlaps one
(separating axis test on the four axes of the rectangle and the box). nuPlan buffers the whole
path-to-go with shapely and takes the nearest intersecting box; here every box in the corridor is
a leader and the vehicle takes the lowest acceleration among them (as safe as the nearest alone,
and equal to it when the nearest is the one that binds).

Per leader (at its first rectangle): the bumper gap along the path, from the vehicle's front to
the box's near extent (0 when the box reaches behind the front); the leader's speed along the
path (its velocity projected on the tangent, as nuPlan projects the leader's velocity on the
agent's heading). A box crossing the corridor is no leader when, moving on at its lateral speed,
it leaves the corridor ``clear_margin`` before the vehicle could reach it (accelerating at its
maximum from its current speed; nuPlan has no such test: its agents brake for every box on their
path, including one about to leave it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.sim.traffic_idm import ReactiveConfig, desired_gap, interaction_accel
from ntt.sim.traffic_paths import LoggedPaths


@dataclass
class Boxes:
    """B boxes at one step: xy (B, 2) centre (m, global), yaw (B,), length / width (B,) (m),
    vel (B, 2) (m/s, global), on_log (B,) bool, agent (B,) index in the tracks (-1: the ego)."""

    xy: np.ndarray
    yaw: np.ndarray
    length: np.ndarray
    width: np.ndarray
    vel: np.ndarray
    on_log: np.ndarray
    agent: np.ndarray


@dataclass
class Followers:
    """M reactive vehicles: rows (M,) into the LoggedPaths, agent (M,) index in the tracks,
    s / v (M,) progress (m) and speed (m/s), length / width (M,) (m), accel (M,) maximum
    acceleration (m/s^2), on_log (M,) bool."""

    rows: np.ndarray
    agent: np.ndarray
    s: np.ndarray
    v: np.ndarray
    length: np.ndarray
    width: np.ndarray
    accel: np.ndarray
    on_log: np.ndarray


def leader_accel(paths: LoggedPaths, fol: Followers, boxes: Boxes, cfg: ReactiveConfig) -> np.ndarray:
    """(M,) the lowest IDM interaction acceleration (m/s^2) over each vehicle's leaders; +inf for
    a vehicle without one (see the module docstring). A box is a possible leader of a vehicle if
    it is the ego, or if the vehicle or the box is off its log (``on_log`` False)."""
    out = np.full(len(fol.rows), np.inf)
    hl, hw = fol.length / 2, fol.width / 2 + cfg.corridor_margin
    reach = hl + cfg.lookahead_min + desired_gap(fol.v, np.zeros_like(fol.v), cfg)
    reach = np.minimum(reach, paths.end - fol.s)
    centre, _ = paths.at(fol.rows, fol.s)
    d2 = ((boxes.xy[None] - centre[:, None]) ** 2).sum(-1)  # (M, B) squared centre distances
    near = d2 <= ((reach + hw)[:, None] + np.hypot(boxes.length, boxes.width)[None] / 2) ** 2
    active = (boxes.agent < 0)[None] | ~fol.on_log[:, None] | ~boxes.on_log[None]
    i, j = np.nonzero(near & active & (boxes.agent[None] != fol.agent[:, None]))
    if not len(i):
        return out
    # the corridor's rectangles: centres at s + (k + 1/2) step, half extents (step / 2, hw)
    k = np.arange(cfg.corridor_samples) + 0.5
    step = reach[i] / cfg.corridor_samples
    along = k[None] * step[:, None]  # (P, K) from the vehicle's centre
    p, t = paths.at(fol.rows[i][:, None], fol.s[i][:, None] + along)  # (P, K, 2)
    n = np.stack([-t[..., 1], t[..., 0]], -1)
    u = np.stack([np.cos(boxes.yaw[j]), np.sin(boxes.yaw[j])], -1)[:, None]  # (P, 1, 2)
    w = np.stack([-u[..., 1], u[..., 0]], -1)
    d = boxes.xy[j][:, None] - p
    cos, sin = np.abs((t * u).sum(-1)), np.abs((t * w).sum(-1))  # (P, K)
    a, c = (step / 2)[:, None], hw[i][:, None]
    bl, bw = (boxes.length[j] / 2)[:, None], (boxes.width[j] / 2)[:, None]
    ext_t, ext_n = bl * cos + bw * sin, bl * sin + bw * cos  # the box's half extents along t, n
    dt_, dn = (d * t).sum(-1), (d * n).sum(-1)
    overlap = (
        (np.abs(dt_) <= a + ext_t)
        & (np.abs(dn) <= c + ext_n)
        & (np.abs((d * u).sum(-1)) <= bl + a * cos + c * sin)
        & (np.abs((d * w).sum(-1)) <= bw + a * sin + c * cos)
    )
    hit = overlap.any(1)
    i, j, first = i[hit], j[hit], overlap[hit].argmax(1)
    r = np.flatnonzero(hit)
    gap = np.maximum(along[r, first] + dt_[r, first] - ext_t[r, first] - hl[i], 0.0)
    tk, nk = t[r, first], n[r, first]
    v_lead = (boxes.vel[j] * tk).sum(-1)
    v_lat = (boxes.vel[j] * nk).sum(-1)
    off = dn[r, first]
    # crossing boxes: time to leave the corridor at the lateral speed vs. time to reach the box
    exit_dist = hw[i] + ext_n[r, first] - np.sign(v_lat) * off
    t_clear = np.divide(exit_dist, np.abs(v_lat), out=np.full(len(r), np.inf), where=np.abs(v_lat) > 1e-6)
    v, acc_max = fol.v[i], fol.accel[i]
    # the earliest the front reaches the box: accelerating at its maximum from its speed
    rise = v + np.sqrt(v * v + 2.0 * acc_max * gap)
    t_reach = np.divide(2.0 * gap, rise, out=np.zeros(len(r)), where=rise > 0)
    lead = t_clear + cfg.clear_margin >= t_reach
    acc = interaction_accel(v, v_lead, gap, acc_max, cfg)
    np.minimum.at(out, i[lead], acc[lead])
    return out
