"""ntt.geometry resampling / simplification and ntt.frames transforms, on hand-worked cases."""

import numpy as np
import pytest

from ntt.frames import from_ego, to_ego, wrap_angle, yaw_to_ego
from ntt.geometry import (
    arc_length,
    distinct_points,
    open_ring,
    point_to_polyline,
    resample_count,
    resample_max_spacing,
    resample_spacing,
    simplify,
)

L_SHAPE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 7.0]])  # 17 m long, corner at arc 10


def test_resample_spacing_on_a_straight_line_is_exact():
    out = resample_spacing(np.array([[0.0, 0.0], [23.0, 0.0]]), 5.0)
    np.testing.assert_allclose(out[:, 0], [0, 5, 10, 15, 20])
    np.testing.assert_allclose(out[:, 1], 0)


def test_resample_spacing_points_sit_every_spacing_along_the_arc():
    out = resample_spacing(L_SHAPE, 2.5)
    arcs = [point_to_polyline(p, L_SHAPE)[1] for p in out]
    np.testing.assert_allclose(arcs, np.arange(len(out)) * 2.5, atol=1e-9)
    assert len(out) == 7  # 0 .. 15; 17 is off the grid
    np.testing.assert_allclose(out[4], [10.0, 0.0])  # the corner lies on the grid


def test_resample_count_keeps_ends_and_spaces_evenly():
    out = resample_count(L_SHAPE, 18)
    np.testing.assert_allclose(out[[0, -1]], L_SHAPE[[0, -1]])
    np.testing.assert_allclose(np.diff([point_to_polyline(p, L_SHAPE)[1] for p in out]), 1.0, atol=1e-9)


def test_resample_max_spacing_bounds_the_gaps_and_keeps_ends():
    out = resample_max_spacing(L_SHAPE, 0.7)
    gaps = np.diff(arc_length(out))
    assert gaps.max() <= 0.7 + 1e-9
    assert len(out) == int(np.ceil(17 / 0.7)) + 1
    np.testing.assert_allclose(out[[0, -1]], L_SHAPE[[0, -1]])
    with pytest.raises(ValueError, match="max_spacing"):
        resample_max_spacing(L_SHAPE, 0.0)


def test_simplify_drops_vertices_within_tolerance_only():
    bump = np.array([[0.0, 0.0], [5.0, 0.4], [10.0, 0.0], [15.0, 3.0], [20.0, 0.0]])
    np.testing.assert_allclose(simplify(bump, 1.0), bump[[0, 2, 3, 4]])
    np.testing.assert_allclose(simplify(bump, 0.3), bump)
    np.testing.assert_allclose(simplify(bump, 5.0), bump[[0, 4]])


def test_to_ego_hand_worked():
    origin, yaw = np.array([10.0, 5.0]), np.pi / 2  # facing north
    np.testing.assert_allclose(
        to_ego(np.array([[10.0, 8.0], [7.0, 5.0]]), origin, yaw), [[3, 0], [0, 3]], atol=1e-12
    )
    np.testing.assert_allclose(yaw_to_ego(np.array([np.pi, -np.pi / 2]), yaw), [np.pi / 2, np.pi])


def test_frames_round_trip_and_wrap():
    rng = np.random.default_rng(0)
    pts, origin = rng.normal(0, 50, (100, 2)), rng.normal(0, 50, 2)
    for yaw in (-3.0, 0.0, 0.7, 3.1):
        np.testing.assert_allclose(from_ego(to_ego(pts, origin, yaw), origin, yaw), pts, atol=1e-9)
        np.testing.assert_allclose(
            np.linalg.norm(to_ego(pts, origin, yaw), axis=1), np.linalg.norm(pts - origin, axis=1)
        )
    w = wrap_angle(np.linspace(-20, 20, 1001))
    assert w.min() > -np.pi and w.max() <= np.pi
    np.testing.assert_allclose(np.cos(w), np.cos(np.linspace(-20, 20, 1001)), atol=1e-12)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_project_points_distance_arc_length_and_side_by_hand():
    import torch

    from ntt.planning.polyline import project_points

    path = torch.tensor([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]])  # along x, then a left turn up y
    pts = torch.tensor([[[4.0, 2.0], [4.0, -3.0], [12.0, 6.0], [7.0, 5.0]]])
    dist, along = project_points(path, pts)
    torch.testing.assert_close(dist, torch.tensor([[2.0, 3.0, 2.0, 3.0]]))
    torch.testing.assert_close(along, torch.tensor([[4.0, 4.0, 16.0, 15.0]]))
    signed, _ = project_points(path, pts, signed=True)
    # left of x: +; right of x: -; right of the +y leg (x > 10): -; left of it (inside the turn): +
    torch.testing.assert_close(signed, torch.tensor([[2.0, -3.0, -2.0, 3.0]]))


def test_unit_vectors_keep_the_direction_and_leave_zero_vectors_zero():
    from ntt.geometry import unit_vectors

    out = unit_vectors(np.array([[3.0, 4.0], [0.0, 0.0], [0.0, -2.0]]))
    np.testing.assert_allclose(out, [[0.6, 0.8], [0.0, 0.0], [0.0, -1.0]])


def test_distinct_points_and_open_ring_by_hand():
    poly = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [1.0, 1e-9], [1.0, 1.0]])
    np.testing.assert_array_equal(distinct_points(poly), [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    ring = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    np.testing.assert_array_equal(open_ring(ring), ring[:3])
    np.testing.assert_array_equal(open_ring(ring[:3]), ring[:3])  # already open: unchanged
