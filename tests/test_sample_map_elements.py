"""Map elements: clipping to the BEV range, crossings as rings, LaneGAP centerline chaining."""

import numpy as np
from synthetic import straight_road_scenario, turn_scenario

from ntt.sample.config import MapElementConfig
from ntt.sample.map_elements import (
    BOUNDARY,
    CENTERLINE,
    CROSSING,
    DIVIDER,
    _ring_pieces,
    build_map_index,
    clip_polyline,
    lanegap_paths,
    map_elements,
)
from ntt.scenario.schema import MapData

BOX = ((-30.0, 30.0), (-15.0, 15.0))


def elements_at(scn, step, cfg=None):
    cfg = cfg or MapElementConfig()
    return map_elements(build_map_index(scn.map, cfg), scn.ego.xy[step], float(scn.ego.yaw[step]), BOX, cfg)


def test_clip_polyline_extends_runs_to_the_range_edge():
    ((piece, a, b),) = clip_polyline(np.array([[-40.0, 0.0], [0.0, 2.0], [40.0, 0.0]]), BOX)
    np.testing.assert_allclose(piece, [[-30.0, 0.5], [0.0, 2.0], [30.0, 0.5]])
    assert (a, b) == (1, 2)


def test_clip_polyline_splits_leaving_and_reentering():
    poly = np.array([[0.0, 0.0], [0.0, 20.0], [10.0, 20.0], [10.0, 0.0]])
    pieces = [p for p, _, _ in clip_polyline(poly, BOX)]
    assert len(pieces) == 2
    np.testing.assert_allclose(pieces[0], [[0, 0], [0, 15]])
    np.testing.assert_allclose(pieces[1], [[10, 15], [10, 0]])


def test_crossing_ring_closed_inside_and_rejoined_when_cut():
    square = np.array([[20.0, -5.0], [25.0, -5.0], [25.0, 5.0], [20.0, 5.0], [20.0, -5.0]])
    (ring,) = _ring_pieces(square, BOX)
    np.testing.assert_allclose(ring, square)
    cut = square + [8.0, 0.0]  # x in [28, 33]: the edge x = 30 cuts it, the seam (28, -5) is inside
    (piece,) = _ring_pieces(cut, BOX)
    np.testing.assert_allclose(piece, [[30, 5], [28, 5], [28, -5], [30, -5]])


def test_lanegap_paths_chain_branch_and_cycle():
    succ = [[1], [2], []]
    pred = [[], [0], [1]]
    assert lanegap_paths(np.array([True, True, False]), succ, pred, 10) == [[0, 1]]
    assert lanegap_paths(np.array([False, True, True]), succ, pred, 10) == [[1, 2]]
    branch_succ, branch_pred = [[1, 2], [], []], [[], [0], [0]]
    assert lanegap_paths(np.ones(3, bool), branch_succ, branch_pred, 10) == [[0, 1], [0, 2]]
    assert lanegap_paths(np.ones(3, bool), branch_succ, branch_pred, 1) == [[0, 1]]
    cycle_succ, cycle_pred = [[1], [0]], [[1], [0]]
    assert lanegap_paths(np.ones(2, bool), cycle_succ, cycle_pred, 10) == [[0, 1]]


def test_elements_have_20_points_inside_the_range():
    for scn in (straight_road_scenario(), turn_scenario()):
        for step in range(15, 170, 25):
            pts, cls = elements_at(scn, step)
            assert pts.dtype == np.float32 and cls.dtype == np.int64
            assert pts.shape == (len(cls), 20, 2) and len(cls) > 0
            assert np.all(np.abs(pts[..., 0]) <= 30 + 1e-4) and np.all(np.abs(pts[..., 1]) <= 15 + 1e-4)
            lengths = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(1)
            assert lengths.min() >= 1.0 - 1e-4


def test_centerline_chained_through_two_lanes_is_one_element():
    scn = straight_road_scenario()  # eastbound lanes 0 = x in [-50, 50], 1 = [50, 150]
    step = int(np.argmin(np.abs(scn.ego.xy[:, 0] - 45.0)))  # range covers x in [15, 75]: both lanes
    pts, cls = elements_at(scn, step)
    own = pts[(cls == CENTERLINE) & (np.abs(pts[:, :, 1]).max(1) < 0.1)]  # the ego lane at y = 0
    assert len(own) == 1
    np.testing.assert_allclose(own[0, [0, -1], 0], [-30.0, 30.0], atol=1e-4)
    assert np.bincount(cls, minlength=4)[[DIVIDER, BOUNDARY, CROSSING, CENTERLINE]].tolist() == [1, 2, 1, 2]


def test_branching_junction_gives_one_element_per_path():
    scn = turn_scenario()
    step = int(np.argmin(np.abs(scn.ego.xy[:, 0] + 20.0)))  # 10 m before the junction
    pts, cls = elements_at(scn, step)
    centre = pts[cls == CENTERLINE]
    ends = centre[:, -1]
    # from the ego lane: one path turns left (ends left / ahead), one goes straight (ends at x = 30, y = 0)
    starts_at_ego_lane = np.abs(centre[:, 0, 1]) < 0.1
    assert starts_at_ego_lane.sum() == 2
    straight = ends[starts_at_ego_lane & (np.abs(ends[:, 1]) < 0.1)]
    np.testing.assert_allclose(straight, [[30.0, 0.0]], atol=1e-4)
    left = ends[starts_at_ego_lane & (ends[:, 1] > 5)]
    # it leaves the range on lane 2 (global x = 1.75, northbound) at the left edge y = 15
    ego_x = scn.ego.xy[step, 0]
    np.testing.assert_allclose(left, [[1.75 - ego_x, 15.0]], atol=1e-4)
    assert scn.ego.yaw[step] == 0.0


def test_short_pieces_and_caps():
    scn = straight_road_scenario()
    scn.map.dividers.append(np.array([[0.0, 1.0], [0.5, 1.0]]))  # 0.5 m, near the ego at step 0
    pts, cls = elements_at(scn, 0)
    assert (cls == DIVIDER).sum() == 1
    pts, cls = elements_at(scn, 0, MapElementConfig(max_centerlines=1))
    assert (cls == CENTERLINE).sum() == 1
    pts, cls = elements_at(scn, 0, MapElementConfig(max_elements=3))
    assert cls.tolist() == [DIVIDER, BOUNDARY, BOUNDARY]


def test_all_frames_at_once_equal_frame_by_frame():
    from ntt.sample.map_elements import map_elements_frames

    cfg = MapElementConfig()
    for scn in (straight_road_scenario(), turn_scenario()):
        index = build_map_index(scn.map, cfg)
        steps = np.arange(0, 200, 7)
        yaws = [float(y) for y in scn.ego.yaw[steps]]
        batch = map_elements_frames(index, scn.ego.xy[steps], yaws, BOX, cfg)
        for (pts, cls), t, yaw in zip(batch, steps, yaws, strict=True):
            want_pts, want_cls = map_elements(index, scn.ego.xy[t], yaw, BOX, cfg)
            assert pts.tobytes() == want_pts.tobytes() and cls.tobytes() == want_cls.tobytes()


def _branching_map(twin_offset: float) -> MapData:
    """Lane 0 (x 0..30) continues into lane 1 (straight to x 60), its twin lane 2 (the same but
    for its end, ``twin_offset`` m aside) and lane 3 (bends left to y 20)."""
    lanes = [
        np.array([[0.0, 0.0], [30.0, 0.0]]),
        np.array([[30.0, 0.0], [45.0, 0.0], [60.0, 0.0]]),
        np.array([[30.0, 0.0], [45.0, 0.0], [60.0, twin_offset]]),
        np.array([[30.0, 0.0], [40.0, 3.0], [45.0, 20.0]]),
    ]
    n = len(lanes)
    return MapData(
        lanes=lanes,
        lane_width=np.full(n, 3.5),
        lane_successors=[[1, 2, 3], [], [], []],
        lane_left=np.full(n, -1),
        lane_right=np.full(n, -1),
        lane_road=np.zeros(n, dtype=np.int64),
        lane_is_connector=np.zeros(n, dtype=bool),
        dividers=[],
        divider_solid=np.zeros(0, dtype=bool),
        boundaries=[],
        crossings=[],
        drivable=[],
    )


def _centerlines(m: MapData, cfg: MapElementConfig | None = None) -> np.ndarray:
    cfg = cfg or MapElementConfig()
    pts, cls = map_elements(build_map_index(m, cfg), np.array([25.0, 0.0]), 0.0, BOX, cfg)
    return pts[cls == CENTERLINE]


def test_near_duplicate_centerlines_are_merged_distinct_ones_stay():
    twins = _centerlines(_branching_map(0.03))  # paths 0-1 and 0-2 differ by <= 3 cm at the end
    assert len(twins) == 2  # straight on (once) and the left bend
    np.testing.assert_allclose(twins[0][-1], [30.0, 0.0], atol=1e-4)  # the first path (0-1) is kept
    assert twins[1][-1, 1] > 10.0
    apart = _centerlines(_branching_map(3.0))  # a real fork: the twin ends 3 m aside
    assert len(apart) == 3
    off = _centerlines(_branching_map(0.03), MapElementConfig(centerline_merge_m=0.0))
    assert len(off) == 3
