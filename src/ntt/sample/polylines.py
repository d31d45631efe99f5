"""Polyline operations on many polylines at once (ragged sets), for the per-frame hot paths.

A ragged set is ``points`` (N, 2) float64, the polylines concatenated, and ``offsets`` (P + 1,)
int: polyline p is ``points[offsets[p]:offsets[p + 1]]`` (every polyline has >= 1 point). Each
function does in a few numpy calls what the one-polyline helpers of :mod:`ntt.geometry` do in a
Python loop, with the same floating-point operations in the same order, so that the results
are equal bit for bit (``tests/test_sample_polylines.py`` compares them).

Clipping to a box (:func:`clip_runs`): a polyline is cut into its contiguous runs of points
inside the box (bounds inclusive); each run is extended to the exact point where its segment
crosses the box edge. A segment whose both ends lie outside is dropped.
"""

from __future__ import annotations

import numpy as np

Box = tuple[tuple[float, float], tuple[float, float]]  # ((x_min, x_max), (y_min, y_max)), ego frame


def inside_box(p: np.ndarray, box: Box) -> np.ndarray:
    """(N,) bool: points (N, 2) inside the box, bounds inclusive."""
    (x0, x1), (y0, y1) = box
    x, y = p[:, 0], p[:, 1]
    return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)


def to_ego_rows(xy: np.ndarray, origin: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """:func:`ntt.frames.to_ego` of points (n, 2), each into its own ego frame (points of several
    frames at once): origin (n, 2) or (2,), cos / sin of the ego yaw (n,) (from scalar
    ``np.cos(yaw)``, as to_ego); the same arithmetic, so the same bits."""
    d = np.asarray(xy, dtype=np.float64) - origin
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=-1)


def gather_ranges(starts: np.ndarray, stops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the ranges [starts[k], stops[k]) concatenated (sum of lengths,) and the
    offsets (K + 1,) of each range in that result."""
    lengths = np.asarray(stops) - starts
    offsets = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=offsets[1:])
    idx = np.arange(offsets[-1]) + np.repeat(starts - offsets[:-1], lengths)
    return idx, offsets


def arc_lengths(points: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(N,) cumulative arc length of every point within its polyline (0 at each first point):
    :func:`ntt.geometry.arc_length` of each polyline, concatenated."""
    lengths = np.diff(offsets)
    if not len(points):
        return np.zeros(0)
    width = int(lengths.max())
    col = np.arange(len(points)) - np.repeat(offsets[:-1], lengths)
    flat = np.repeat(np.arange(len(lengths)) * width, lengths) + col  # (row, col) in a padded grid
    d = points[1:] - points[:-1]
    steps = np.zeros(len(lengths) * width)  # step into each point, 0 at first points and padding
    closes = np.flatnonzero(col > 0)
    steps[flat[closes]] = np.hypot(d[:, 0], d[:, 1])[closes - 1]
    return np.cumsum(steps.reshape(-1, width), axis=1).reshape(-1)[flat]  # sequential per row


def points_at(
    points: np.ndarray, offsets: np.ndarray, cum: np.ndarray, row: np.ndarray, s: np.ndarray
) -> np.ndarray:
    """(Q, 2) points at arc lengths ``s`` (Q,) along polylines ``row`` (Q,), s clamped to the
    polyline's length; ``cum``: :func:`arc_lengths`. Equals :func:`ntt.geometry.interpolate_at`
    (np.interp per coordinate: the segment j with cum[j] <= s < cum[j + 1], the end point at
    s = length, the vertex itself where s hits one exactly)."""
    last = offsets[1:] - 1
    length = cum[last]
    s = np.clip(s, 0.0, length[row])
    # One sorted key for all polylines, 1 m apart; rounding is monotone, so the search can
    # only overshoot the exact segment (never undershoot), and steps back where it did.
    base = np.zeros(len(length))
    np.cumsum(length[:-1] + 1.0, out=base[1:])
    j = np.searchsorted(cum + np.repeat(base, np.diff(offsets)), s + base[row], side="right") - 1
    while (over := cum[j] > s).any():
        j[over] -= 1
    end = j == last[row]
    nxt = np.where(end, j, j + 1)
    p0, c0 = points.take(j, axis=0), cum[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (points.take(nxt, axis=0) - p0) / (cum[nxt] - c0)[:, None]
        out = slope * (s - c0)[:, None] + p0
    return np.where((end | (c0 == s))[:, None], p0, out)


def resample_rows(
    points: np.ndarray, offsets: np.ndarray, counts: np.ndarray, cum: np.ndarray | None = None
) -> np.ndarray:
    """(sum counts, 2): polyline p resampled to ``counts[p]`` points evenly spaced along its
    arc, first and last kept (:func:`ntt.geometry.resample_count` per polyline; a count of 0
    leaves the polyline out)."""
    cum = arc_lengths(points, offsets) if cum is None else cum
    length = cum[offsets[1:] - 1]
    row = np.repeat(np.arange(len(counts)), counts)
    out_first = np.cumsum(counts) - counts
    s = (np.arange(len(row)) - out_first[row]) * (length / np.maximum(counts - 1, 1))[row]  # np.linspace
    ends = counts > 1
    s[(out_first + counts - 1)[ends]] = length[ends]
    return points_at(points, offsets, cum, row, s)


def resample_max_spacing_rows(
    points: np.ndarray, offsets: np.ndarray, max_spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ntt.geometry.resample_max_spacing` of every polyline: the resampled ragged set
    (points, offsets)."""
    if max_spacing <= 0:
        raise ValueError(f"max_spacing must be > 0, got {max_spacing}")
    cum = arc_lengths(points, offsets)
    counts = np.maximum(np.ceil(cum[offsets[1:] - 1] / max_spacing - 1e-9).astype(np.int64) + 1, 2)
    new_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return resample_rows(points, offsets, counts, cum), new_offsets


def edge_points(p_out: np.ndarray, q_in: np.ndarray, box: Box) -> np.ndarray:
    """(n, 2): where each segment from ``p_out`` (n, 2, outside) to ``q_in`` (n, 2, inside)
    enters the box: p + t (q - p) with t the largest of 0 and the per-axis entry fractions."""
    lo, hi = np.array([box[0][0], box[1][0]]), np.array([box[0][1], box[1][1]])
    d = q_in - p_out
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(p_out < lo, (lo - p_out) / d, np.where(p_out > hi, (hi - p_out) / d, 0.0))
    return p_out + t.max(1, initial=0.0)[:, None] * d


def clip_runs(
    points: np.ndarray, offsets: np.ndarray, box: Box, inside: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """In-range runs of every polyline, each extended to the box edge where it does not start /
    end at its polyline's ends (see the module docstring).

    Returns the pieces as a ragged set (points (K, 2), offsets (R + 1,)) and per run its polyline
    (R,), first point index and end index (R,) into ``points``; ``inside``: inside_box(points)."""
    inside = inside_box(points, box) if inside is None else inside
    n = len(points)
    head = np.zeros(n + 1, bool)  # head[i]: point i starts a polyline; head[n]: the end
    head[offsets] = True
    step = np.diff(np.concatenate([[False], inside, [False]]).view(np.int8))  # +1 enters, -1 leaves
    a = np.flatnonzero((step[:-1] == 1) | (inside & head[:-1]))
    b = np.flatnonzero((step[1:] == -1) | (inside & head[1:])) + 1
    row = np.searchsorted(offsets, a, side="right") - 1
    before, after = ~head[a], ~head[b]
    ends = np.concatenate([a[before] - 1, b[after]])  # the outside point of each crossing segment
    near = np.concatenate([a[before], b[after] - 1])  # and its inside point
    edges = edge_points(points.take(ends, axis=0), points.take(near, axis=0), box)
    idx, piece_offsets = gather_ranges(a - before, b + after)
    n_pre = int(before.sum())
    idx[piece_offsets[:-1][before]] = n + np.arange(n_pre)
    idx[piece_offsets[1:][after] - 1] = n + n_pre + np.arange(len(ends) - n_pre)
    return np.concatenate([points, edges]).take(idx, axis=0), piece_offsets, row, a, b


def clip_polyline(poly: np.ndarray, box: Box) -> list[tuple[np.ndarray, int, int]]:
    """In-range runs of one polyline (N, 2): (piece (K, 2), first index, end index) per run."""
    pts, offs, _, a, b = clip_runs(np.asarray(poly, dtype=np.float64), np.array([0, len(poly)]), box)
    return [(pts[offs[r] : offs[r + 1]], int(a[r]), int(b[r])) for r in range(len(a))]


def polyline_distances(a: np.ndarray, others: np.ndarray) -> np.ndarray:
    """(K,) distance between polyline a (N, 2) and each of others (K, N, 2): the farthest any
    point of one lies from the other polyline (symmetric Hausdorff distance over the points)."""

    def to_polylines(p: np.ndarray, q: np.ndarray) -> np.ndarray:  # p (K, N, 2) points, q (K, N, 2) lines
        s0, d = q[:, None, :-1], np.diff(q, axis=1)[:, None]
        t = np.clip(((p[:, :, None] - s0) * d).sum(-1) / np.maximum((d**2).sum(-1), 1e-12), 0.0, 1.0)
        return np.linalg.norm(s0 + t[..., None] * d - p[:, :, None], axis=-1).min(-1).max(-1)

    a = np.broadcast_to(a, others.shape)
    return np.maximum(to_polylines(a, others), to_polylines(others, a))
