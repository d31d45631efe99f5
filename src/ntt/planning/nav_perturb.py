"""Test-time perturbations of the navigation path, for the robustness sweep.

Applied to a collated batch's ``nav_path`` (B, m + 1, 2) (ego frame, meters) before the model
sees it; the model keeps getting m + 1 points. In the order applied:

0. **exit swap** (``exit_swap``, the counterfactual of the decision samples,
   :mod:`ntt.sample.decision`): on each decision sample the path is replaced by the stored path
   through another legal exit of the junction ahead (``exit_nav[j]``, j >= 1 drawn per sample
   among the sample's other exits; the same road-level path and noise up to the junction entry),
   and ``nav_exit`` (B,) int64 records j (0 on the other samples, whose path is kept). It needs
   the batch's exit keys, so :func:`perturb_batch` applies it, not :func:`perturb_nav_path`.
1. **wrong turn** (``wrong_turn``): the route turns the other way. At the first path point where
   the direction has turned by more than ``turn_angle_deg`` from the initial direction (that of
   the first segment), the rest of the path is mirrored about the incoming direction line (the
   line through that point along the segment before it): a left turn becomes a right turn. A path
   without such a turn gets one: the points beyond the first point at >= ``turn_after_m`` of arc
   length are rotated by ``new_turn_deg`` about it, to the left or the right (drawn per sample).
2. **longitudinal shift** (``longitudinal_m`` = s): the path moved s m along itself; point i is
   the point at arc length s_i + s of the (wrong-turned) path, s_i its own arc length, so the
   spacing along the arc is kept; past the end the path is extended along its last segment,
   before the start (s < 0) along its first.
3. **lateral bias** (``lateral_m`` = b): every point moved b m along the path's local left
   normal (central differences, as the data's own lateral noise,
   :func:`ntt.sample.navigation.left_normals`), to the left or the right (drawn per sample). The
   moved points lie exactly |b| from the original path on straight parts and on the outer side
   of a bend; on the inner side of a bend turning by theta at a point, |b| cos(theta / 2).
4. **dropped points** (``drop_points`` = k): k interior points (drawn per sample) are replaced by
   linear interpolation between their nearest kept neighbours (by index: a coarser route
   resampled at the original spacing); the end points are always kept.

Every random choice (a side, the dropped points, the swapped-in exit) is drawn from a hash of
(``seed``, ``meta[i]``) (the scenario index and key-frame step of sample i), so a sample's
perturbation does not depend on the batch size, the batch order or the device. A zero
perturbation returns the batch itself (:func:`perturb_batch`) and ``nav_path`` itself
(:func:`perturb_nav_path`). Everything is vectorised over the batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from ntt.planning.polyline import arc_lengths, check_polylines, left_normals, points_at

# streams of the per-sample hash, one per random choice
_LATERAL_SIDE, _DROP_ORDER, _TURN_SIDE, _EXIT_CHOICE = 1, 2, 3, 4


@dataclass
class NavPerturbation:
    """One test-time perturbation of the navigation path (see the module docstring).

    lateral_m: lateral bias b (m); the side (sign) is drawn per sample (0: none).
    longitudinal_m: shift s along the path (m; > 0 forwards, < 0 backwards; 0: none).
    drop_points: interior points replaced by interpolation (0: none; at most m - 1).
    wrong_turn: mirror the path's turn (or add one) (False: none).
    exit_swap: on decision samples, the path through another exit of the junction ahead (False: none).
    seed: seed of the per-sample draws (0).
    turn_angle_deg: a path has turned once its direction differs from the initial one by more
        than this (30 deg).
    turn_after_m: a path without a turn gets one at this arc length (15 m).
    new_turn_deg: the angle of that added turn (90 deg).
    """

    lateral_m: float = 0.0
    longitudinal_m: float = 0.0
    drop_points: int = 0
    wrong_turn: bool = False
    exit_swap: bool = False
    seed: int = 0
    turn_angle_deg: float = 30.0
    turn_after_m: float = 15.0
    new_turn_deg: float = 90.0

    def __post_init__(self) -> None:
        if self.drop_points < 0:
            raise ValueError(f"NavPerturbation.drop_points must be >= 0, got {self.drop_points}")
        if not 0.0 < self.turn_angle_deg < 180.0:
            raise ValueError(f"NavPerturbation.turn_angle_deg must be in (0, 180), got {self.turn_angle_deg}")
        if self.turn_after_m < 0.0:
            raise ValueError(f"NavPerturbation.turn_after_m must be >= 0, got {self.turn_after_m}")

    @property
    def moves_path(self) -> bool:
        """True when a path error of steps 1-4 is set (:func:`perturb_nav_path` changes the path)."""
        return bool(self.lateral_m or self.longitudinal_m or self.drop_points or self.wrong_turn)

    @property
    def is_identity(self) -> bool:
        """True when nothing is perturbed (:func:`perturb_batch` returns its input)."""
        return not (self.moves_path or self.exit_swap)

    @property
    def name(self) -> str:
        """A short name for tables and metric keys, e.g. ``lateral_2m``, ``longitudinal_-5m``,
        ``drop_3+wrong_turn``, ``exit_swap``, ``lateral_1.5m_seed1``; ``clean`` for the zero
        perturbation."""
        parts = ["exit_swap"] if self.exit_swap else []
        parts += [f"lateral_{self.lateral_m:g}m"] if self.lateral_m else []
        parts += [f"longitudinal_{self.longitudinal_m:g}m"] if self.longitudinal_m else []
        parts += [f"drop_{self.drop_points}"] if self.drop_points else []
        parts += ["wrong_turn"] if self.wrong_turn else []
        if not parts:
            return "clean"
        return "+".join(parts) + (f"_seed{self.seed}" if self.seed else "")


def perturb_batch(batch: dict[str, Tensor], p: NavPerturbation) -> dict[str, Tensor]:
    """The batch with its ``nav_path`` perturbed by ``p`` (steps 0-4 of the module docstring;
    with ``exit_swap`` also ``nav_exit``); ``batch`` itself when ``p`` is the identity."""
    if p.is_identity:
        return batch
    out = dict(batch)
    if p.exit_swap:
        missing = [k for k in ("decision", "exit_nav", "exit_mask") if k not in batch]
        if missing:
            raise ValueError(f"exit_swap needs the decision keys {missing}: rebuild the data (ntt-data)")
        keys = batch["meta"].cpu().numpy().astype(np.uint64)
        out["nav_path"], out["nav_exit"] = swap_exit(
            batch["nav_path"], batch["exit_nav"], batch["exit_mask"], batch["decision"], keys, p.seed
        )
    out["nav_path"] = perturb_nav_path(out["nav_path"], batch["meta"], p)
    return out


def swap_exit(
    nav_path: Tensor, exit_nav: Tensor, exit_mask: Tensor, decision: Tensor, keys: np.ndarray, seed: int
) -> tuple[Tensor, Tensor]:
    """Step 0: (path (B, m + 1, 2), nav_exit (B,) int64). nav_path (B, m + 1, 2); exit_nav
    (B, X, m + 1, 2) and exit_mask (B, X) bool, the exits' paths (exit 0: the route's); decision
    (B,) bool; keys (B, 2) uint64 (meta). On a decision sample with n >= 2 exits, exit j = 1 +
    (hash mod (n - 1)) is swapped in; the other samples keep their path (nav_exit 0)."""
    count = exit_mask.sum(dim=1).cpu().numpy().astype(np.int64)
    swap = decision.bool().cpu().numpy() & (count >= 2)
    draw = (sample_hash(keys, seed, _EXIT_CHOICE) % np.maximum(count - 1, 1).astype(np.uint64)).astype(
        np.int64
    )
    j = torch.from_numpy(np.where(swap, 1 + draw, 0)).to(nav_path.device)
    picked = exit_nav.gather(
        1, j.clamp_max(exit_nav.shape[1] - 1)[:, None, None, None].expand(-1, 1, *exit_nav.shape[2:])
    )
    return torch.where((j > 0)[:, None, None], picked[:, 0], nav_path), j


def perturb_nav_path(nav_path: Tensor, meta: Tensor, p: NavPerturbation) -> Tensor:
    """The navigation path (B, m + 1, 2) (m, ego frame) of ``nav_path`` (B, m + 1, 2) perturbed
    by steps 1-4 of ``p`` (step 0 needs the batch: :func:`perturb_batch`); ``meta`` (B, 2) int64
    (scenario index, key-frame step) keys the per-sample draws. Without a step 1-4 error it
    returns ``nav_path`` itself (bit-identical)."""
    check_polylines(nav_path)
    if meta.shape != (nav_path.shape[0], 2) or meta.dtype != torch.int64:
        raise ValueError(
            f"meta must be (B, 2) int64 with B = {nav_path.shape[0]}, got {tuple(meta.shape)} {meta.dtype}"
        )
    if p.drop_points > nav_path.shape[1] - 2:
        raise ValueError(
            f"drop_points={p.drop_points} but a path of {nav_path.shape[1]} points has "
            f"{nav_path.shape[1] - 2} interior points"
        )
    if not p.moves_path:
        return nav_path
    keys = meta.cpu().numpy().astype(np.uint64)
    path = nav_path
    if p.wrong_turn:
        path = wrong_turn(path, random_side(keys, p.seed, _TURN_SIDE).to(path), p)
    if p.longitudinal_m:
        path = points_at(path, arc_lengths(path) + p.longitudinal_m)
    if p.lateral_m:
        side = random_side(keys, p.seed, _LATERAL_SIDE).to(path)
        path = path + (side * p.lateral_m)[:, None, None] * left_normals(path)
    if p.drop_points:
        path = drop_points(path, dropped_mask(keys, p.seed, path.shape[1], p.drop_points).to(path.device))
    return path


def wrong_turn(path: Tensor, side: Tensor, p: NavPerturbation) -> Tensor:
    """Step 1 of the module docstring: path (B, N, 2), side (B,) +-1 (the side of an added turn,
    + = left) -> (B, N, 2). The points up to the turn point are unchanged."""
    seg = path[:, 1:] - path[:, :-1]  # (B, N - 1, 2)
    heading = torch.atan2(seg[..., 1], seg[..., 0])
    step = torch.remainder(heading[:, 1:] - heading[:, :-1] + math.pi, 2 * math.pi) - math.pi
    turned = torch.cat([torch.zeros_like(heading[:, :1]), step.cumsum(dim=1)], dim=1)  # vs segment 0
    exceeds = turned.abs() > math.radians(p.turn_angle_deg)  # (B, N - 1): segment j has turned
    has_turn = exceeds.any(dim=1)
    corner = exceeds.int().argmax(dim=1)  # first turned segment j >= 1 starts at point j
    incoming = _take(seg, (corner - 1).clamp_min(0)[:, None]).squeeze(1)
    u = incoming / incoming.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    ux, uy = u[:, 0], u[:, 1]
    mirror = torch.stack([2 * ux * ux - 1, 2 * ux * uy, 2 * ux * uy, 2 * uy * uy - 1], -1).view(-1, 2, 2)
    # no turn: the first point at >= turn_after_m (none: past the end, nothing moves)
    pivot = (arc_lengths(path) < p.turn_after_m).sum(dim=1)
    angle = side * math.radians(p.new_turn_deg)
    c, s = angle.cos(), angle.sin()
    rotate = torch.stack([c, -s, s, c], -1).view(-1, 2, 2)
    corner = torch.where(has_turn, corner, pivot)
    transform = torch.where(has_turn[:, None, None], mirror, rotate)
    index = torch.arange(path.shape[1], device=path.device)
    origin = _take(path, corner.clamp_max(path.shape[1] - 1)[:, None])  # (B, 1, 2)
    rel = (path - origin)[..., None, :]  # (B, N, 1, 2); per-sample elementwise, not a batched matmul
    moved = origin + (transform[:, None] * rel).sum(-1)
    return torch.where((index[None] > corner[:, None])[..., None], moved, path)


def drop_points(path: Tensor, dropped: Tensor) -> Tensor:
    """Step 4: path (B, N, 2), dropped (B, N) bool (never the end points) -> (B, N, 2), every
    dropped point linearly interpolated (by index) between its nearest kept neighbours."""
    index = torch.arange(path.shape[1], device=path.device).expand_as(dropped)
    before = torch.where(dropped, -1, index).cummax(dim=1).values
    after = torch.where(dropped, path.shape[1], index).flip(1).cummin(dim=1).values.flip(1)
    span = (after - before).clamp_min(1)  # kept points: before = after, weight 0
    w = ((index - before) / span).to(path.dtype)[..., None]
    start = _take(path, before)
    return start + w * (_take(path, after) - start)


def _take(path: Tensor, index: Tensor) -> Tensor:
    """path (B, N, 2), index (B, K) long -> path[b, index[b, k]] (B, K, 2)."""
    return path.gather(1, index[..., None].expand(-1, -1, 2))


def sample_hash(keys: np.ndarray, seed: int, stream: int, extra: np.ndarray | None = None) -> np.ndarray:
    """64-bit hash (uint64) of (seed, stream, keys[i, 0], keys[i, 1][, extra]) per sample
    (splitmix64 finaliser chained over the fields); keys (B, 2) uint64, extra (E,) uint64 ->
    (B,) or, with extra, (B, E)."""
    h = _mix(np.full(len(keys), np.uint64(seed % (1 << 64))) ^ np.uint64(stream))
    for column in keys.T:
        h = _mix(h ^ column)
    return h if extra is None else _mix(h[:, None] ^ extra[None, :])


def random_side(keys: np.ndarray, seed: int, stream: int) -> Tensor:
    """A side (B,) float, +1 (left) or -1 (right), per sample from the hash."""
    bit = (sample_hash(keys, seed, stream) >> np.uint64(63)).astype(np.float64)
    return torch.from_numpy(1.0 - 2.0 * bit)


def dropped_mask(keys: np.ndarray, seed: int, num_points: int, k: int) -> Tensor:
    """(B, num_points) bool, k interior points True per sample, drawn from the hash: the
    interior points with the k smallest hashes."""
    interior = np.arange(1, num_points - 1, dtype=np.uint64)
    order = np.argsort(sample_hash(keys, seed, _DROP_ORDER, interior), axis=1, kind="stable")
    mask = np.zeros((len(keys), num_points), dtype=bool)
    np.put_along_axis(mask, order[:, :k] + 1, True, axis=1)
    return torch.from_numpy(mask)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 finaliser (uint64 arithmetic wraps modulo 2^64)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))
