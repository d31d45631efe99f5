"""Ragged polyline operations: bit-for-bit equal to the one-polyline helpers and to a slow clip."""

import numpy as np
import pytest

from ntt.geometry import arc_length, interpolate_at, resample_count, resample_max_spacing
from ntt.sample.polylines import (
    arc_lengths,
    clip_runs,
    edge_points,
    inside_box,
    points_at,
    resample_max_spacing_rows,
    resample_rows,
)

BOX = ((-30.0, 30.0), (-15.0, 15.0))


def random_polylines(seed: int, n: int = 120) -> list[np.ndarray]:
    """Random walks of 1..30 points around the box, some with repeated points and on a 0.25 m grid."""
    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(n):
        p = np.cumsum(rng.normal(0.0, rng.choice([0.3, 2.0, 10.0]), (rng.integers(1, 30), 2)), 0)
        p += rng.uniform(-40, 40, 2)
        if len(p) > 2 and rng.random() < 0.3:
            p[1] = p[0]  # a zero-length segment
        if rng.random() < 0.3:
            p = np.round(p * 4) / 4  # points exactly on the box edges happen
        polys.append(p)
    return polys


def ragged(polys: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return np.concatenate(polys), np.concatenate([[0], np.cumsum([len(p) for p in polys])])


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", [0, 1])
def test_arc_length_and_resampling_equal_the_geometry_helpers_bit_for_bit(seed):
    polys = random_polylines(seed)
    pts, offs = ragged(polys)
    cum = arc_lengths(pts, offs)
    assert same_bits(cum, np.concatenate([arc_length(p) for p in polys]))
    counts = np.random.default_rng(seed).integers(0, 25, len(polys))  # 0: left out
    want = [resample_count(p, c) for p, c in zip(polys, counts, strict=True) if c > 0]
    assert same_bits(resample_rows(pts, offs, counts), np.concatenate(want))
    dense, dense_offs = resample_max_spacing_rows(pts, offs, 0.7)
    want = [resample_max_spacing(p, 0.7) for p in polys]
    assert same_bits(dense, np.concatenate(want))
    assert np.diff(dense_offs).tolist() == [len(p) for p in want]
    row = np.repeat(np.arange(len(polys)), np.diff(offs))  # every vertex exactly, and beyond the ends
    for s in (cum, cum + 0.3, cum - 0.3):
        want = np.concatenate(
            [interpolate_at(p, s[a:b]) for p, a, b in zip(polys, offs[:-1], offs[1:], strict=True)]
        )
        assert same_bits(points_at(pts, offs, cum, row, s), want)
    with pytest.raises(ValueError, match="max_spacing"):
        resample_max_spacing_rows(pts, offs, 0.0)


def slow_clip(poly: np.ndarray, box) -> list[tuple[np.ndarray, int, int]]:
    """Reference: walk the points, one run per maximal stretch inside, edges by edge_points."""
    inside = inside_box(poly, box)
    out, a = [], None
    for i in range(len(poly) + 1):
        if i < len(poly) and inside[i]:
            a = i if a is None else a
        elif a is not None:
            piece = list(poly[a:i])
            if a > 0:
                piece.insert(0, edge_points(poly[a - 1 : a], poly[a : a + 1], box)[0])
            if i < len(poly):
                piece.append(edge_points(poly[i : i + 1], poly[i - 1 : i], box)[0])
            out.append((np.array(piece), a, i))
            a = None
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clip_runs_equals_the_point_walk(seed):
    polys = random_polylines(seed)
    pts, offs = ragged(polys)
    pieces, piece_offs, row, a, b = clip_runs(pts, offs, BOX)
    want = [(k, run) for k, p in enumerate(polys) for run in slow_clip(p, BOX)]
    assert len(want) == len(row) > 50
    for r, (k, (piece, ra, rb)) in enumerate(want):
        assert row[r] == k and (a[r] - offs[k], b[r] - offs[k]) == (ra, rb)
        assert same_bits(pieces[piece_offs[r] : piece_offs[r + 1]], piece)


def test_edge_point_hand_worked():
    p = edge_points(
        np.array([[-40.0, 0.0], [0.0, 20.0], [40.0, 25.0]]),
        np.array([[0.0, 2.0], [0.0, 0.0], [20.0, 5.0]]),
        BOX,
    )
    np.testing.assert_allclose(p, [[-30.0, 0.5], [0.0, 15.0], [30.0, 15.0]])  # the last: both axes out
