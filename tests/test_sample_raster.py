"""The sensor raster: orientation, static layers, sensor effects, no future leakage, determinism."""

import numpy as np
from synthetic import Mover, _seg, build, straight_road_scenario, turn_scenario

from ntt.sample.builder import build_samples
from ntt.sample.config import RasterConfig, SampleConfig
from ntt.sample.raster import RasterGrid, agent_layers, box_cells, occluded

GRID = RasterGrid(((-30.0, 30.0), (-15.0, 15.0)), 0.5)
CLEAN = RasterConfig(noise=False)


def test_grid_follows_the_frames_convention():
    assert GRID.shape == (120, 60)
    np.testing.assert_allclose(GRID.centres[0], [29.75, 14.75])  # row 0 front, column 0 left
    np.testing.assert_allclose(GRID.centres[-1], [-29.75, -14.75])
    assert RasterGrid(GRID.box, 0.25).shape == (240, 120)


def cells(boxes, cfg=CLEAN, rng=None):
    return agent_layers([np.asarray(boxes, float).reshape(-1, 5)], np.zeros((1, 2)), GRID, cfg, rng)[0]


def test_box_ahead_left_sets_exactly_its_cells_in_the_upper_left():
    out = cells([[10.0, 5.0, 4.0, 2.0, 0.0]])  # x in [8, 12], y in [4, 6]
    expected = np.zeros((120, 60), np.uint8)
    expected[36:44, 18:22] = 255  # centres x = 11.75 .. 8.25, y = 5.75 .. 4.25
    np.testing.assert_array_equal(out, expected)
    rotated = cells([[0.0, 0.0, 4.0, 2.0, np.pi / 2]])  # now 4 m along y, 2 m along x
    rows, cols = np.nonzero(rotated)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (58, 61, 26, 33)


def test_box_cells_agrees_with_a_brute_force_test():
    rng = np.random.default_rng(0)
    boxes = np.column_stack(
        [
            rng.uniform(-35, 35, 30),
            rng.uniform(-18, 18, 30),
            rng.uniform(0.5, 12, 30),
            rng.uniform(0.5, 3, 30),
        ]
        + [rng.uniform(-np.pi, np.pi, 30)]
    )
    b, i, j = box_cells(boxes, GRID)
    got = {(int(x), int(y), int(z)) for x, y, z in zip(b, i, j, strict=True)}
    c = GRID.centres.reshape(120, 60, 2)
    want = set()
    for k, (x, y, length, width, yaw) in enumerate(boxes):
        d = c - (x, y)
        lx, ly = (
            np.cos(yaw) * d[..., 0] + np.sin(yaw) * d[..., 1],
            -np.sin(yaw) * d[..., 0] + np.cos(yaw) * d[..., 1],
        )
        want |= {
            (k, int(r), int(q))
            for r, q in np.argwhere((np.abs(lx) <= length / 2) & (np.abs(ly) <= width / 2))
        }
    assert got == want and len(want) > 100


def test_occlusion_hand_worked():
    occluder = np.array([[10.0, 0.0, 2.0, 2.0, 0.0]])  # spans bearings +-atan(1 / 9) .. seen from the origin
    pts = np.array([[20.0, 0.0], [20.0, 5.0], [5.0, 0.0], [20.0, 2.0], [20.0, 2.5]])
    zero, none, view = np.zeros(5, int), np.full(5, -1), np.zeros((1, 2))
    hidden = occluded(pts, zero, none, occluder, zero[:1], view)
    np.testing.assert_array_equal(
        hidden, [True, False, False, True, False]
    )  # atan(2/20) < atan(1/9) < atan(2.5/20)
    assert not occluded(pts[:1], zero[:1], zero[:1], occluder, zero[:1], view)[0]  # its own cells stay
    inside = np.array([[10.0, 0.0]])
    assert not occluded(pts[:1], zero[:1], none[:1], occluder, zero[:1], inside)[0]  # viewer inside: ignored
    two_views = np.array([[0.0, 0.0], [20.0, 10.0]])  # occluders of frame 0 do not hide frame 1 cells
    assert not occluded(pts[:1], np.ones(1, int), none[:1], occluder, zero[:1], two_views)[0]


def test_sensor_effects():
    near, far = [10.0, 0.0, 4.0, 2.0, 0.0], [20.0, 0.0, 4.0, 2.0, 0.0]
    only_occlusion = RasterConfig(miss_prob=0.0, false_rate=0.0, position_std=0.0)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(
        cells([near, far], only_occlusion, rng), cells([near], CLEAN)
    )  # far one hidden
    assert not cells([near, far], RasterConfig(miss_prob=1.0, false_rate=0.0), rng).any()
    ghosts = cells([], RasterConfig(false_rate=20.0), np.random.default_rng(1))
    assert 0 < (ghosts > 0).sum() < 20 * 16 * 1.1
    jitter = RasterConfig(miss_prob=0.0, false_rate=0.0, position_std=1.0, occlusion=False)
    moved = cells([near], jitter, np.random.default_rng(2))
    assert moved.any() and not np.array_equal(moved, cells([near], CLEAN))


def test_static_layers_of_the_straight_road():
    s = build_samples(straight_road_scenario(), SampleConfig(raster=CLEAN))[5]
    assert s["meta"][1] == 40  # the ego at global x = 40, y = -1.75, facing +x
    r = s["raster"]
    assert r.shape == (8, 120, 60) and r.dtype == np.uint8 and set(np.unique(r)) <= {0, 255}
    y = 15.0 - (np.arange(60) + 0.5) * 0.5  # column centres, ego frame; the road is y in [-1.75, 5.25]
    inside, outside = (y > -1.75 + 0.3) & (y < 5.25 - 0.3), (y < -1.75 - 0.3) | (y > 5.25 + 0.3)
    assert (r[0][:, inside] == 255).all() and (r[0][:, outside] == 0).all()
    divider_cols = np.flatnonzero(r[1].any(0))
    np.testing.assert_allclose(y[divider_cols].mean(), 1.75, atol=0.3)  # global y = 0
    boundary_y = y[np.flatnonzero(r[2].any(0))]
    assert np.abs(boundary_y - (-1.75)).min() < 0.5 and np.abs(boundary_y - 5.25).min() < 0.5
    crossing_rows = np.flatnonzero(r[3].any(1))  # x in [58, 62] global = [18, 22] ahead
    np.testing.assert_allclose(29.75 - crossing_rows * 0.5, np.arange(21.75, 18.0, -0.5))


def test_agent_history_channels_and_orientation():
    scn = straight_road_scenario(num_agents=0)
    ego = Mover(scn.ego.xy[[0, -1]], 0.0, 10.0)
    lane = _seg((-50, -1.75 + 5.0), (450, -1.75 + 5.0))  # 5 m left of the ego lane
    follow = build(scn.map, ego, [Mover(lane, 60.0, 10.0)], [0, 1, 2, 3, 4], 200, "t")
    r = build_samples(follow, SampleConfig(raster=CLEAN))[0]["raster"]  # the agent keeps 10 m ahead, 5 m left
    rows, cols = np.nonzero(r[7])
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (35, 44, 18, 21)  # upper-left quarter
    # history boxes are drawn in the t0 frame: 5 m (10 rows) further back per earlier key frame
    centre_rows = [np.nonzero(r[ch])[0].mean() for ch in range(4, 8)]
    np.testing.assert_allclose(np.diff(centre_rows), -10.0)
    parked = build(scn.map, ego, [Mover(lane, 80.0, 0.0)], [0, 1, 2, 3, 4], 200, "t")
    r = build_samples(parked, SampleConfig(raster=CLEAN))[0]["raster"]
    assert r[4].any() and all(np.array_equal(r[ch], r[7]) for ch in range(4, 7))


def test_future_agent_motion_never_enters_the_raster():
    scn = turn_scenario()
    base = build_samples(scn, SampleConfig(), seed=4)
    t = int(base[8]["meta"][1])
    scn.agents.xy[:, t + 1 :] += 7.0
    scn.agents.yaw[:, t + 1 :] += 1.0
    scn.ego.xy[t + 1 :] += 3.0
    changed = build_samples(scn, SampleConfig(), seed=4)
    for a, b in zip(base, changed, strict=True):
        if a["meta"][1] <= t:
            np.testing.assert_array_equal(a["raster"], b["raster"])
    assert not np.array_equal(base[12]["raster"], changed[12]["raster"])


def test_same_seed_same_bytes():
    scn = straight_road_scenario(num_agents=12)
    a, b = build_samples(scn, SampleConfig(), seed=9), build_samples(scn, SampleConfig(), seed=9)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        assert all(x[k].tobytes() == y[k].tobytes() for k in x)
    c = build_samples(scn, SampleConfig(), seed=10)
    assert any(x["raster"].tobytes() != z["raster"].tobytes() for x, z in zip(a, c, strict=True))


def test_worn_markings():
    scn = straight_road_scenario()
    gone = build_samples(scn, SampleConfig(raster=RasterConfig(worn_prob=1.0)))[0]["raster"]
    kept = build_samples(scn, SampleConfig(raster=RasterConfig(worn_prob=0.0)))[0]["raster"]
    assert not gone[1].any() and kept[1].any()
    np.testing.assert_array_equal(gone[2], kept[2])  # boundaries are curbs, never worn


def test_polygon_fill_equals_matplotlib_contains_points():
    from matplotlib.path import Path

    from ntt.sample.static_raster import StaticRaster, _fill

    rng = np.random.default_rng(3)
    sr = StaticRaster(np.zeros((80, 100), np.uint8), -10.0, -5.0, 0.25)
    polygons = []
    for k in range(12):
        n = rng.integers(3, 12)
        ang = (
            np.sort(rng.uniform(0, 2 * np.pi, n)) if k % 2 else rng.uniform(0, 2 * np.pi, n)
        )  # some self-crossing
        p = rng.uniform(-2, 12, 2) + rng.uniform(1, 8, (n, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])
        if k % 3 == 0:
            p = np.round(p * 8) / 8  # vertices on cell-centre rows and columns: the tie cases
        polygons.append(p)
    polygons.append(np.array([[0.0, 0.0], [5.0, 5.0]]))  # < 3 points: contains nothing
    _fill(sr, polygons, 2)
    r, c = np.mgrid[0:80, 0:100]
    centres = np.stack([sr.x0 + (c + 0.5) * sr.res, sr.y0 + (r + 0.5) * sr.res], -1).reshape(-1, 2)
    want = np.zeros(len(centres), bool)
    for p in polygons[:-1]:
        want |= Path(p).contains_points(centres)
    np.testing.assert_array_equal(sr.bits.reshape(-1) == 4, want)
    assert 500 < want.sum() < want.size  # the polygons overlap the grid and its edges


def random_boxes(rng, n):
    xy = np.column_stack([rng.uniform(-35, 35, n), rng.uniform(-18, 18, n)])
    size = np.column_stack([rng.uniform(0.5, 8, n), rng.uniform(0.5, 3, n)])
    return np.column_stack([xy, size, rng.uniform(-np.pi, np.pi, n)])


def test_shadow_broad_phase_drops_no_hidden_cell():
    from ntt.sample.raster import shadow_candidates

    rng = np.random.default_rng(5)
    for _ in range(5):
        boxes, frame = random_boxes(rng, 60), np.sort(rng.integers(0, 4, 60))
        views = rng.uniform(-3, 3, (4, 2))
        b, i, j = box_cells(boxes, GRID)
        cells, cell_frame, owner = GRID.centres[i * 60 + j], frame[b], b
        every = occluded(cells, cell_frame, owner, boxes, frame, views)
        box, occ = shadow_candidates(boxes, frame, boxes, frame, views)
        first, stop = np.searchsorted(b, box, "left"), np.searchsorted(b, box, "right")
        pairs = np.concatenate(
            [np.arange(x, y) for x, y in zip(first, stop, strict=True)] or [np.zeros(0, int)]
        )
        pruned = occluded(
            cells, cell_frame, owner, boxes, frame, views, (pairs, np.repeat(occ, stop - first))
        )
        np.testing.assert_array_equal(pruned, every)
        assert every.sum() > 20 and len(box) < 0.5 * (np.bincount(frame) ** 2).sum()  # it prunes


def test_batched_layers_equal_frame_by_frame():
    from ntt.sample.raster import agent_layers_frames
    from ntt.sample.static_raster import build_static_raster, static_layers, static_layers_frames

    rng = np.random.default_rng(8)
    boxes = [[random_boxes(rng, int(rng.integers(0, 12))) for _ in range(4)] for _ in range(3)]
    views = rng.uniform(-2, 2, (3, 4, 2))
    cfg = RasterConfig(false_rate=1.0, miss_prob=0.2)
    single = [
        agent_layers(b, v, GRID, cfg, np.random.default_rng(k))
        for k, (b, v) in enumerate(zip(boxes, views, strict=True))
    ]
    flat = np.concatenate([x for b in boxes for x in b])
    frame = np.repeat(np.arange(12), [len(x) for b in boxes for x in b])
    rngs = [np.random.default_rng(k) for k in range(3)]
    batch = agent_layers_frames(flat, frame, views.reshape(-1, 2), GRID, cfg, rngs)
    np.testing.assert_array_equal(batch, np.concatenate(single))
    scn = turn_scenario()
    sr = build_static_raster(scn.map, scn.ego.xy, 34.0, cfg, np.random.default_rng(0))
    steps = [20, 90, 140]
    yaws = [float(scn.ego.yaw[t]) for t in steps]
    frames = static_layers_frames(sr, GRID, scn.ego.xy[steps], yaws)
    for f, t in enumerate(steps):
        np.testing.assert_array_equal(frames[f], static_layers(sr, GRID, scn.ego.xy[t], yaws[f]))
    assert frames[:, 0].any() and frames[:, 1].any()


def test_worn_markings_draw_line_after_line():
    from ntt.geometry import arc_length, resample_max_spacing
    from ntt.sample.static_raster import DIVIDERS, StaticRaster, _stamp, build_static_raster

    scn = turn_scenario()
    cfg = RasterConfig(worn_prob=0.5, worn_stretch=2.0)
    sr = build_static_raster(scn.map, scn.ego.xy, 34.0, cfg, np.random.default_rng(4))
    ref = StaticRaster(np.zeros_like(sr.bits), sr.x0, sr.y0, sr.res)
    rng = np.random.default_rng(4)
    for line in scn.map.dividers:  # one rng draw per 2 m stretch of each line, in order
        pts = resample_max_spacing(line, sr.res / 2)
        stretch = (arc_length(pts) // cfg.worn_stretch).astype(int)
        _stamp(ref, pts[rng.random(stretch[-1] + 1)[stretch] >= cfg.worn_prob], cfg.line_width, DIVIDERS)
    got, want = (sr.bits >> DIVIDERS) & 1, ref.bits >> DIVIDERS
    np.testing.assert_array_equal(got, want)
    assert (
        0.2
        < got.sum() / ((build_static_raster(scn.map, scn.ego.xy, 34.0, CLEAN, None).bits >> 1) & 1).sum()
        < 0.8
    )
