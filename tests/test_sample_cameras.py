"""The six surround cameras: the rig's projection (ntt.camera_rig), the renderer (ntt.sample.cameras)
against hand-worked pixels, the sample's BEV raster and a brute-force ray caster, the Sample keys
(off by default, no other key changed) and the viz panel."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from ntt.camera_rig import (
    CAMERA_TRANSLATIONS,
    CAMERA_YAWS_DEG,
    CAMERAS,
    REAR_AXLE_TO_CENTRE,
    camera_intrinsic,
    camera_rotation,
    project,
)
from ntt.sample import cameras as cams
from ntt.sample.builder import ScenarioContext, build_samples
from ntt.sample.config import CameraConfig, SampleConfig
from ntt.sample.static_raster import StaticRaster
from ntt.scenario.nuscenes.synthetic import sensors
from ntt.scenario.nuscenes.synthetic.poses import REAR_AXLE_TO_CENTRE as POSES_REAR_AXLE
from ntt.scenario.procedural import TownStyle, TrafficConfig, generate_scenario
from ntt.viz.sample import sample_figure
from ntt.vocabulary import AGENT_HEIGHTS, CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE

CAM = {name: i for i, name in enumerate(CAMERAS)}
EXACT = CameraConfig(enabled=True, noise=False)
SHORT = TrafficConfig(duration_s=8.0)
F_1600 = 1266.417  # the nuScenes front camera's focal length (pixels) at 1600 x 900


# ---------------------------------------------------------------------------------------------- the rig


def test_the_rig_is_the_one_source_of_the_mounts_and_the_rear_axle():
    assert CAMERAS == (
        "CAM_FRONT",
        "CAM_FRONT_RIGHT",
        "CAM_FRONT_LEFT",
        "CAM_BACK",
        "CAM_BACK_LEFT",
        "CAM_BACK_RIGHT",
    )
    assert pytest.approx(4.084 / 2 - 0.657) == REAR_AXLE_TO_CENTRE and POSES_REAR_AXLE == REAR_AXLE_TO_CENTRE
    for channel, translation, yaw in zip(CAMERAS, CAMERA_TRANSLATIONS, CAMERA_YAWS_DEG, strict=True):
        assert sensors.MOUNTS[channel].translation == translation
        assert sensors.MOUNTS[channel].yaw == pytest.approx(np.deg2rad(yaw))
    assert sensors.camera_intrinsic((1600, 900)) == [
        [F_1600, 0.0, 800.0],
        [0.0, F_1600, 450.0],
        [0.0, 0.0, 1.0],
    ]


def test_camera_rotation_turns_the_optical_axis_to_its_yaw():
    r = camera_rotation(np.deg2rad(55.0))  # CAM_FRONT_LEFT
    c, s = np.cos(np.deg2rad(55.0)), np.sin(np.deg2rad(55.0))
    np.testing.assert_allclose(r @ [0, 0, 1], [c, s, 0], atol=1e-12)  # z forward: along the yaw
    np.testing.assert_allclose(r @ [1, 0, 0], [s, -c, 0], atol=1e-12)  # x right: the yaw's right
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, -1], atol=1e-12)  # y down


def test_a_point_ahead_lands_on_the_hand_computed_pixel_of_cam_front_only():
    pixels, depth, in_view = project(np.array([[20.0, 2.0, 1.0]]), 1600, 900)
    # from CAM_FRONT (1.70, 0.016, 1.51): 18.3 m ahead, 1.984 m left, 0.51 m down
    assert in_view[:, 0].tolist() == [True, False, False, False, False, False]
    assert depth[CAM["CAM_FRONT"], 0] == pytest.approx(18.3)
    np.testing.assert_allclose(
        pixels[CAM["CAM_FRONT"], 0], [800 - F_1600 * 1.984 / 18.3, 450 + F_1600 * 0.51 / 18.3], rtol=1e-9
    )
    # at 176 x 96 the same point in proportion (f and the centre scale with the width / height)
    small, _, _ = project(np.array([[20.0, 2.0, 1.0]]), 176, 96)
    f = F_1600 / 1600 * 176
    np.testing.assert_allclose(small[0, 0], [88 - f * 1.984 / 18.3, 48 + f * 0.51 / 18.3], rtol=1e-9)


@pytest.mark.parametrize(
    ("bearing_deg", "seen_by"),
    [
        (180.0, {"CAM_BACK"}),  # straight behind: CAM_BACK's 180 +- 32.3 deg only
        (27.0, {"CAM_FRONT", "CAM_FRONT_LEFT"}),  # front 0 +- 32.3 and front left 55 +- 32.3 overlap
        (-27.0, {"CAM_FRONT", "CAM_FRONT_RIGHT"}),
        (82.0, {"CAM_FRONT_LEFT", "CAM_BACK_LEFT"}),  # 55 + 32.3 = 87.3 > 82 > 110 - 32.3 = 77.7
        (-120.0, {"CAM_BACK_RIGHT"}),
        (145.0, set()),  # between back left (up to 142.3) and back (from 147.7): the blind wedge
        (-145.0, set()),
    ],
)
def test_points_around_the_car_are_seen_by_the_cameras_whose_fields_hold_them(bearing_deg, seen_by):
    # half the horizontal field of view: atan(800 / 1266.417) = 32.28 deg; 100 m away the mounts'
    # offsets (< 1.7 m) move a bearing by < 1 deg, less than the margins to the fields' edges
    a = np.deg2rad(bearing_deg)
    _, _, in_view = project(np.array([[100 * np.cos(a), 100 * np.sin(a), 1.5]]), 1600, 900)
    assert {CAMERAS[c] for c in np.flatnonzero(in_view[:, 0])} == seen_by
    assert np.rad2deg(np.arctan(800 / F_1600)) == pytest.approx(32.28, abs=0.01)


# ---------------------------------------------------------------------------------------------- ground


def test_the_ground_point_of_a_pixel_is_the_hand_computed_one():
    geo = cams.camera_geometry(EXACT)
    f = F_1600 / 1600 * 176
    # CAM_FRONT's bottom row, column 88: ray (0.5 / f, 47.5 / f, 1) in the camera frame, 1.51 m up
    pixel = CAM["CAM_FRONT"] * 96 * 176 + 95 * 176 + 88
    depth = 1.51 * f / 47.5
    (k,) = np.flatnonzero(geo.ground_pixel == pixel)
    np.testing.assert_allclose(geo.ground_xy[k], [1.70 - 1.385 + depth, 0.016 - 0.5 / f * depth], atol=1e-9)
    # the horizon row 48 (centre 48.5: 0.5 px below it) lies 1.51 f / 0.5 = 420 m away: haze; row 47 is sky
    assert geo.background[CAM["CAM_FRONT"] * 96 * 176 + 48 * 176] == cams.HAZE
    assert geo.background[CAM["CAM_FRONT"] * 96 * 176 + 47 * 176] == cams.SKY
    assert geo.reach > 60.0 and geo.reach < 60.0 / np.cos(np.arctan(88 / f)) + 2.0  # max depth, off axis


def _pixel_classes(images: np.ndarray) -> np.ndarray:
    """(6 * H * W,) the ground class of each pixel by its colour (-1: not a ground colour)."""
    rgb = images.transpose(0, 2, 3, 1).reshape(-1, 3)
    match = (rgb[:, None] == cams.GROUND_PALETTE[None]).all(-1)
    return np.where(match.any(1), match.argmax(1), -1)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_ground_agrees_with_the_bev_raster_of_the_same_sample(seed):
    scn = generate_scenario(seed, TownStyle.default(), SHORT)
    samples = build_samples(scn, SampleConfig(cameras=EXACT), 0, 0)
    geo = cams.camera_geometry(EXACT)
    x, y = geo.ground_xy[:, 0], geo.ground_xy[:, 1]
    in_range = np.flatnonzero((np.abs(x) < 30) & (np.abs(y) < 15))
    i = np.floor((30 - x[in_range]) / 0.5).astype(int)  # raster rows from the front edge (0.5 m cells)
    j = np.floor((15 - y[in_range]) / 0.5).astype(int)
    counts = {c: np.zeros(2) for c in ("road", "off_road", "crossing", "marking")}
    for s in samples:
        got = _pixel_classes(s["cam_images"])[geo.ground_pixel[in_range]]  # agents' pixels: -1
        raster = s["raster"][:4] > 0  # drivable, dividers, boundaries, crossings
        near = np.zeros_like(raster)  # a channel set in the 3 x 3 cells around
        padded = np.pad(raster, ((0, 0), (1, 1), (1, 1)))
        for di in range(3):
            for dj in range(3):
                near |= padded[:, di : di + 120, dj : dj + 60]
        for name, hit, want in (
            ("road", got == cams.ROAD, raster[0, i, j]),
            ("off_road", got == cams.OFF_ROAD, ~raster[0, i, j]),
            ("crossing", got == cams.CROSSING, raster[3, i, j]),
            ("marking", got == cams.DIVIDER, near[1, i, j]),
            ("marking", got == cams.BOUNDARY, near[2, i, j]),
        ):
            counts[name] += [want[hit].sum(), hit.sum()]
    share = {name: agree / total for name, (agree, total) in counts.items()}
    assert all(total > 1000 for _, total in counts.values()), counts
    # the camera samples the static raster at its 0.25 m cells, the BEV at 0.5 m cell centres:
    # they differ only within a cell of an edge (a 0.5 m shift of the camera's ground drops road to 99.7 %)
    assert share["road"] >= 0.9999 and share["off_road"] >= 0.9999, share
    assert share["crossing"] >= 0.95, share
    assert share["marking"] >= 0.999, share


def test_the_static_raster_covers_the_cameras_ground():
    scn = generate_scenario(2, TownStyle.default(), SHORT)
    cfg = SampleConfig(cameras=EXACT)
    sr = ScenarioContext.build(scn, cfg, 0, 0).static
    geo = cams.camera_geometry(EXACT)
    for t in range(0, scn.num_steps, 10):
        c, s = np.cos(scn.ego.yaw[t]), np.sin(scn.ego.yaw[t])
        gx = c * geo.ground_xy[:, 0] - s * geo.ground_xy[:, 1] + scn.ego.xy[t, 0]
        gy = s * geo.ground_xy[:, 0] + c * geo.ground_xy[:, 1] + scn.ego.xy[t, 1]
        assert gx.min() >= sr.x0 and gx.max() < sr.x0 + sr.bits.shape[1] * sr.res
        assert gy.min() >= sr.y0 and gy.max() < sr.y0 + sr.bits.shape[0] * sr.res
    bev_only = ScenarioContext.build(scn, SampleConfig(), 0, 0).static
    assert bev_only.bits.size < sr.bits.size  # without cameras the raster covers the BEV range only


# ---------------------------------------------------------------------------------------------- agents


def _blank() -> StaticRaster:
    """An all off-road static raster around the origin."""
    return StaticRaster(np.zeros((800, 800), np.uint8), -100.0, -100.0, 0.25)


def _render(boxes: list, classes: list, cfg: CameraConfig = EXACT, seed: int = 0) -> np.ndarray:
    return cams.render_cameras(
        cams.camera_geometry(cfg),
        _blank(),
        np.zeros(2),
        0.0,
        np.array(boxes, np.float64).reshape(-1, 5),
        np.array(classes, np.int64),
        cfg,
        np.random.default_rng(seed),
    )


def _agent_classes(images: np.ndarray) -> np.ndarray:
    """(6, H, W) the agent class shown at each pixel by its colour (-1: ground)."""
    rgb = images.transpose(0, 2, 3, 1)
    shades = np.minimum(cams.AGENT_PALETTE[:, None].astype(float) * cams.FACE_SHADES[None, :, None], 255)
    shades = np.rint(shades).astype(np.uint8)  # (4, 5, 3) every class x face colour
    match = (rgb[..., None, None, :] == shades).all(-1).any(-1)  # (6, H, W, 4)
    return np.where(match.any(-1), match.argmax(-1), -1)


def _heights(classes: list) -> np.ndarray:
    return np.asarray(AGENT_HEIGHTS)[np.array(classes)]


def _corners_vehicle(box: list, height: float) -> np.ndarray:
    """(8, 3) corners of a box (ego frame x, y, length, width, yaw) in the vehicle (rear axle) frame."""
    x, y, length, width, yaw = box
    c, s = np.cos(yaw), np.sin(yaw)
    out = []
    for z in (0.0, height):
        for lx, ly in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            lx, ly = lx * length / 2, ly * width / 2
            out.append([x + c * lx - s * ly + REAR_AXLE_TO_CENTRE, y + s * lx + c * ly, z])
    return np.array(out)


def _inside_hull(points: np.ndarray, hull: np.ndarray) -> np.ndarray:
    return Delaunay(hull).find_simplex(points) >= 0


def test_a_box_ahead_covers_its_projected_hull_and_a_nearer_box_hides_a_farther_one():
    car, person = [15.0, 0.0, 4.5, 1.8, 0.3], [8.0, 0.3, 0.7, 0.7, 0.0]
    front = CAM["CAM_FRONT"]
    centres = np.stack(np.meshgrid(np.arange(176) + 0.5, np.arange(96) + 0.5), -1)  # (96, 176, 2) (u, v)
    hulls = {}
    for name, box, cls in (("car", car, VEHICLE), ("person", person, PEDESTRIAN)):
        uv, _, in_view = project(_corners_vehicle(box, AGENT_HEIGHTS[cls]), 176, 96)
        assert in_view[front].all()  # every corner inside CAM_FRONT
        hulls[name] = _inside_hull(centres.reshape(-1, 2), uv[front]).reshape(96, 176)
    alone = _agent_classes(_render([car], [VEHICLE]))[front]
    assert (alone[hulls["car"]] == VEHICLE).all() and (alone[~hulls["car"]] == -1).all()
    assert hulls["car"].sum() > 100
    both = _agent_classes(_render([car, person], [VEHICLE, PEDESTRIAN]))[front]
    assert (both[hulls["person"]] == PEDESTRIAN).all()  # in front of the car
    assert (both[hulls["car"] & ~hulls["person"]] == VEHICLE).all()
    assert (hulls["car"] & hulls["person"]).sum() > 20  # they do overlap in the picture
    np.testing.assert_array_equal(
        _render([person, car], [PEDESTRIAN, VEHICLE]), _render([car, person], [VEHICLE, PEDESTRIAN])
    )
    # faces (five distinct shades): the car, turned 0.3 rad left, is seen from behind its left side
    shown = _render([car], [VEHICLE])[front].transpose(1, 2, 0)[hulls["car"]]
    shades = np.rint(np.minimum(cams.AGENT_PALETTE[VEHICLE] * cams.FACE_SHADES[:, None], 255))
    assert len(np.unique(shades, axis=0)) == 5
    faces = {
        name for name, colour in zip(cams.FACE_NAMES, shades, strict=True) if (shown == colour).all(1).any()
    }
    assert faces == {"back", "left"}


def _ray_cast(boxes: list, classes: list) -> np.ndarray:
    """(6, H, W) the class of the nearest box each pixel centre's ray meets at a depth >= NEAR_M
    (-1: none), by slab tests in each box's frame: the renderer's oracle."""
    out = np.full((6, 96, 176), -1)
    k_inv = np.linalg.inv(camera_intrinsic(176, 96))
    v, u = np.mgrid[0:96, 0:176] + 0.5
    rays_cam = np.stack([u, v, np.ones_like(u)], -1) @ k_inv.T  # camera z = 1: the ray parameter is the depth
    for c in range(6):
        eye = np.array(CAMERA_TRANSLATIONS[c]) - [REAR_AXLE_TO_CENTRE, 0, 0]
        rays = rays_cam @ camera_rotation(np.deg2rad(CAMERA_YAWS_DEG[c])).T
        best = np.full((96, 176), np.inf)
        for (x, y, length, width, yaw), cls, h in zip(boxes, classes, _heights(classes), strict=True):
            cy, sy = np.cos(yaw), np.sin(yaw)
            to_box = np.array([[cy, sy, 0], [-sy, cy, 0], [0, 0, 1]])
            o = to_box @ (eye - [x, y, h / 2])
            d = rays @ to_box.T
            half = np.array([length / 2, width / 2, h / 2])
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (-half - o) / d, (half - o) / d
            t_in = np.minimum(t1, t2).max(-1)
            t_out = np.maximum(t1, t2).min(-1)
            entry = np.maximum(t_in, cams.NEAR_M)
            hit = (entry <= t_out) & (entry < best)
            best[hit], out[c][hit] = entry[hit], cls
    return out


def test_the_boxes_are_drawn_as_a_ray_caster_sees_them_clipped_at_the_near_plane():
    boxes = [
        [15.0, 0.0, 4.5, 1.8, 0.3],  # ahead
        [8.0, 0.3, 0.7, 0.7, 0.0],  # ahead, nearer: hides part of the first
        [-10.0, 3.0, 1.8, 0.6, 1.0],  # behind left
        [0.5, 2.6, 8.0, 0.8, 0.0],  # alongside on the left, reaching behind the front cameras' near planes
        [3.0, -7.0, 4.8, 2.0, 1.57],  # right, across
    ]
    classes = [VEHICLE, PEDESTRIAN, CYCLIST, OBSTACLE, VEHICLE]
    got, want = _agent_classes(_render(boxes, classes)), _ray_cast(boxes, classes)
    assert (want >= 0).sum() > 5000 and (want == OBSTACLE).any(axis=(1, 2)).sum() >= 3
    assert (got != want).sum() <= 3, np.argwhere(got != want)[:10]  # pixel centres on an edge at most


# ---------------------------------------------------------------------------------------------- noise


def test_the_photometric_noise_has_its_knobs_spread_and_is_seeded():
    sky = _render([], [])[:, :, :40]  # the sky rows of every image: one flat colour
    pixel = CameraConfig(enabled=True, brightness_std=0.0, contrast_std=0.0, pixel_noise_std=4.0)
    diff = _render([], [], pixel)[:, :, :40].astype(float) - sky
    assert diff.std() == pytest.approx(4.0, rel=0.05) and abs(diff.mean()) < 0.1
    bright = CameraConfig(enabled=True, brightness_std=10.0, contrast_std=0.0, pixel_noise_std=0.0)
    offsets = _render([], [], bright, seed=3).astype(float) - _render([], [])
    per_image = offsets.reshape(6, -1)
    assert (per_image.std(1) < 0.6).all() and per_image.mean(1).std() > 2.0  # one offset per image
    np.testing.assert_array_equal(_render([], [], pixel, seed=5), _render([], [], pixel, seed=5))
    assert (_render([], [], pixel, seed=5) != _render([], [], pixel, seed=6)).any()


# ---------------------------------------------------------------------------------------------- the Sample


def test_cameras_are_off_by_default_and_change_no_other_key():
    assert not SampleConfig().cameras.enabled
    scn = generate_scenario(4, TownStyle.default(), SHORT)
    off = build_samples(scn, SampleConfig(), 3, 7)
    on = build_samples(scn, SampleConfig(cameras=CameraConfig(enabled=True)), 3, 7)
    again = build_samples(scn, SampleConfig(cameras=CameraConfig(enabled=True)), 3, 7)
    other_seed = build_samples(scn, SampleConfig(cameras=CameraConfig(enabled=True)), 3, 8)
    assert len(off) == len(on) > 0
    for a, b, c, d in zip(off, on, again, other_seed, strict=True):
        assert not {"cam_images", "cam_intrinsics", "cam_to_ego"} & set(a)
        assert set(b) == set(a) | {"cam_images", "cam_intrinsics", "cam_to_ego"}
        for key in a:
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)
            assert b[key].dtype == a[key].dtype
        for key in b:
            np.testing.assert_array_equal(c[key], b[key], err_msg=key)
        assert (d["cam_images"] != b["cam_images"]).any()


def test_the_camera_keys_shapes_and_calibration():
    scn = generate_scenario(4, TownStyle.default(), SHORT)
    s = build_samples(scn, SampleConfig(cameras=CameraConfig(enabled=True)), 0, 0)[0]
    assert s["cam_images"].shape == (6, 3, 96, 176) and s["cam_images"].dtype == np.uint8
    assert s["cam_intrinsics"].shape == (6, 3, 3) and s["cam_intrinsics"].dtype == np.float32
    assert s["cam_to_ego"].shape == (6, 4, 4) and s["cam_to_ego"].dtype == np.float32
    f = 1266.417 / 1600 * 176
    np.testing.assert_allclose(
        s["cam_intrinsics"], np.broadcast_to([[f, 0, 88], [0, f, 48], [0, 0, 1]], (6, 3, 3))
    )
    # the camera origin -> its mount, the rear axle 1.385 m behind the ego centre
    origin = s["cam_to_ego"] @ [0, 0, 0, 1]
    mounts = np.array(CAMERA_TRANSLATIONS) - [1.385, 0, 0]
    np.testing.assert_allclose(origin, np.concatenate([mounts, np.ones((6, 1))], 1), atol=1e-6)
    np.testing.assert_allclose(origin[CAM["CAM_FRONT"], :3], [0.315, 0.016, 1.51], atol=1e-6)
    axis = s["cam_to_ego"] @ [0, 0, 1, 0]  # the optical axis
    yaw = np.deg2rad(CAMERA_YAWS_DEG)
    np.testing.assert_allclose(axis[:, :3], np.stack([np.cos(yaw), np.sin(yaw), 0 * yaw], 1), atol=1e-6)
    np.testing.assert_array_equal(s["cam_to_ego"][:, 3], np.broadcast_to([0, 0, 0, 1], (6, 4)))


def test_the_sample_picture_shows_the_six_cameras_in_the_nuscenes_layout():
    scn = generate_scenario(4, TownStyle.default(), SHORT)
    s = build_samples(scn, SampleConfig(cameras=CameraConfig(enabled=True)), 0, 0)[0]
    fig = sample_figure(s)
    images = {ax.get_title(): ax for ax in fig.axes if ax.get_images() and ax.get_title() in CAM}
    assert len(images) == 6
    top = lambda name: images[name].get_position().y0  # noqa: E731
    left = lambda name: images[name].get_position().x0  # noqa: E731
    for row in (
        ("CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT"),
        ("CAM_BACK_LEFT", "CAM_BACK", "CAM_BACK_RIGHT"),
    ):
        assert left(row[0]) < left(row[1]) < left(row[2])
        assert top(row[0]) == pytest.approx(top(row[1])) == pytest.approx(top(row[2]))
    assert top("CAM_FRONT") > top("CAM_BACK")
    for name, ax in images.items():
        np.testing.assert_array_equal(
            ax.get_images()[0].get_array(), s["cam_images"][CAM[name]].transpose(1, 2, 0)
        )
    without = sample_figure({k: v for k, v in s.items() if not k.startswith("cam_")})
    assert len(without.axes) == 1
