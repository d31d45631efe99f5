"""The six surround camera images of a key frame (Sample keys ``cam_images``, ``cam_intrinsics``,
``cam_to_ego``): a cheap semantic renderer of the procedural world, seen from the rig of
:mod:`ntt.camera_rig` (settings: :class:`ntt.sample.config.CameraConfig`).

Ground
    Per image size, once (:func:`camera_geometry`): the ray from each camera's optical centre
    through each pixel centre, intersected with the ground z = 0. Where it hits in front of the
    camera at a depth (along the optical axis) of at most ``max_depth_m`` the pixel shows that
    ground point, else haze (below the horizon, farther) or sky (at or above it). Per sample, the
    ground points go to the global frame by the ego pose at t0 and look up the scenario's static
    raster (:class:`ntt.sample.static_raster.StaticRaster`, nearest cell, one gather for all six
    images): the pixel's ground class is the first of boundary, divider, crossing, road
    (drivable) that the cell holds, else off-road (sidewalk, verge; also outside the raster).
Agents
    The t0 agent boxes of the sample (``agent_box``, ``agent_class``; the ego's own box is not
    among them) as cuboids on the ground, ``ntt.vocabulary.AGENT_HEIGHTS`` tall. Each face turned towards a
    camera is clipped to the camera's near plane (``NEAR_M``), projected, and filled over the
    ground: the pixels whose centre passes the half-plane test of every edge, solved row by row
    of the face's bounding window for the span of columns (the visible faces of a box fill the
    convex hull of its projected corners). The boxes of an image are drawn far first (by the
    distance of their centres from the camera), so a nearer box hides a farther one. A face is
    its class colour times the face's shade (:data:`FACE_SHADES`: five distinct ones, the top
    brightest, then front, left, right and back, so that shape and heading read).
Photometric noise (``noise``)
    Per image a brightness offset (normal, ``brightness_std`` grey levels) and a contrast factor
    about mid-grey 128 (1 + normal(0, ``contrast_std``)), then per pixel and channel an integer
    noise (normal, ``pixel_noise_std``, quantized to 256 equally likely levels). Drawn from the
    rng given (the builder's camera stream, seeded by (seed, scenario, t0)), in that order: 6
    brightness, 6 contrast draws, then one byte per pixel and channel.
Palette (RGB, 0..255)
    :data:`GROUND_PALETTE` per :data:`GROUND_CLASSES`, :data:`AGENT_PALETTE` per
    ``ntt.vocabulary.AGENT_CLASSES``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist

import numpy as np

from ntt.camera_rig import CAMERAS, REAR_AXLE_TO_CENTRE, camera_intrinsic, camera_to_vehicle
from ntt.sample.config import CameraConfig
from ntt.sample.polylines import gather_ranges
from ntt.sample.static_raster import BOUNDARIES, CROSSINGS, DIVIDERS, DRIVABLE, StaticRaster
from ntt.vocabulary import AGENT_HEIGHTS

GROUND_CLASSES = ("sky", "haze", "off_road", "road", "crossing", "divider", "boundary")
SKY, HAZE, OFF_ROAD, ROAD, CROSSING, DIVIDER, BOUNDARY = range(len(GROUND_CLASSES))
GROUND_PALETTE = np.array(
    [
        (150, 190, 235),  # sky: light blue
        (185, 190, 195),  # haze: ground beyond max_depth_m, pale grey
        (105, 125, 85),  # off-road: sidewalk / verge, olive
        (75, 75, 80),  # road: drivable area, asphalt grey
        (200, 200, 185),  # crossing: pedestrian crossing, pale
        (240, 240, 230),  # divider: lane markings, white
        (150, 125, 100),  # boundary: kerb, brown
    ],
    dtype=np.uint8,
)
AGENT_PALETTE = np.array(  # per agent class (ntt.vocabulary.AGENT_CLASSES)
    [
        (200, 45, 40),  # vehicle: red
        (245, 165, 30),  # pedestrian: orange
        (40, 160, 215),  # cyclist: blue
        (190, 70, 190),  # obstacle: magenta
    ],
    dtype=np.uint8,
)
NEAR_M = 0.1  # near clipping plane of the cameras (m along the optical axis)

# A box's corners: bottom 0..3 then top 4..7, counter-clockwise seen from above starting front left
# (local x forward, y left, in half lengths / widths); its faces as corner quads and their shades.
_CORNERS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]) / 2
_FACES = np.array([[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [4, 5, 6, 7]])
FACE_NAMES = ("left", "back", "right", "front", "top")
FACE_SHADES = np.array([0.85, 0.55, 0.7, 1.0, 1.2])  # colour factor per face (clipped to 255)


def _class_of_bits() -> np.ndarray:
    """(16,) uint8: the ground class of a static cell value (bits: ntt.sample.static_raster)."""
    table, bits = np.full(16, OFF_ROAD, dtype=np.uint8), np.arange(16)
    for channel, cls in (
        (DRIVABLE, ROAD),
        (CROSSINGS, CROSSING),
        (DIVIDERS, DIVIDER),
        (BOUNDARIES, BOUNDARY),
    ):
        table[(bits >> channel) & 1 == 1] = cls  # in rising priority
    return table


_BITS_CLASS = _class_of_bits()


@dataclass(frozen=True)
class CameraGeometry:
    """The rig at one image size, in the Sample's ego frame (box centre; x forward, y left, z up).

    intrinsics (6, 3, 3), cam_to_ego (6, 4, 4): camera frame -> ego frame; background (6 * H * W,)
    uint8: the ground class of every pixel without a ground point (SKY, HAZE; OFF_ROAD elsewhere);
    ground_pixel (G,) int64: the pixels (flat index into (6, H, W)) with a ground point and
    ground_xy (G, 2) those points (m); reach: the largest distance of a ground point from the ego
    centre (m)."""

    width: int
    height: int
    intrinsics: np.ndarray
    cam_to_ego: np.ndarray
    background: np.ndarray
    ground_pixel: np.ndarray
    ground_xy: np.ndarray
    reach: float

    @property
    def pixels(self) -> int:
        """H * W: pixels per image."""
        return self.width * self.height


def camera_geometry(cfg: CameraConfig) -> CameraGeometry:
    """The rig of ``cfg``'s image size and depth, computed once per (width, height, max_depth_m)."""
    return _geometry(cfg.width, cfg.height, cfg.max_depth_m)


@lru_cache(maxsize=8)
def _geometry(width: int, height: int, max_depth_m: float) -> CameraGeometry:
    k = camera_intrinsic(width, height)
    cam_to_ego = camera_to_vehicle()
    cam_to_ego[:, 0, 3] -= REAR_AXLE_TO_CENTRE
    v, u = np.mgrid[0:height, 0:width] + 0.5
    rays = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u)], -1).reshape(-1, 3)
    rays = rays @ cam_to_ego[:, :3, :3].transpose(0, 2, 1)  # (6, H * W, 3) in the ego frame, camera z = 1
    eye = cam_to_ego[:, :3, 3]
    with np.errstate(divide="ignore"):
        depth = np.where(rays[..., 2] < 0, -eye[:, 2:3] / rays[..., 2], np.inf)  # along the optical axis
    ground = (depth <= max_depth_m).ravel()
    background = np.where(np.isfinite(depth), HAZE, SKY).astype(np.uint8).ravel()
    background[ground] = OFF_ROAD
    hit = (eye[:, None, :2] + depth[..., None] * rays[..., :2]).reshape(-1, 2)[ground]
    return CameraGeometry(
        width=width,
        height=height,
        intrinsics=np.repeat(k[None], len(CAMERAS), axis=0),
        cam_to_ego=cam_to_ego,
        background=background,
        ground_pixel=np.flatnonzero(ground),
        ground_xy=hit,
        reach=float(np.hypot(hit[:, 0], hit[:, 1]).max()) if len(hit) else 0.0,
    )


def ground_classes(geo: CameraGeometry, sr: StaticRaster, origin: np.ndarray, yaw: float) -> np.ndarray:
    """(6 * H * W,) uint8 :data:`GROUND_CLASSES` of every pixel of the six images at the ego pose
    (global box centre ``origin`` (2,), heading ``yaw`` rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = geo.ground_xy[:, 0], geo.ground_xy[:, 1]
    col = np.floor((c * x - s * y + origin[0] - sr.x0) / sr.res).astype(np.int64)
    row = np.floor((s * x + c * y + origin[1] - sr.y0) / sr.res).astype(np.int64)
    h, w = sr.bits.shape
    ok = (row.view(np.uint64) < h) & (col.view(np.uint64) < w)  # negatives wrap to huge
    bits = np.where(ok, sr.bits.reshape(-1).take(np.where(ok, row * w + col, 0)), 0)
    out = geo.background.copy()
    out[geo.ground_pixel] = _BITS_CLASS.take(bits)
    return out


def render_cameras(
    geo: CameraGeometry,
    sr: StaticRaster,
    origin: np.ndarray,
    yaw: float,
    boxes: np.ndarray,
    classes: np.ndarray,
    cfg: CameraConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """(6, 3, H, W) uint8 RGB images of the cameras (:data:`ntt.camera_rig.CAMERAS` order) at the ego
    pose (global box centre ``origin`` (2,), heading ``yaw``), with the agent boxes (n, 5) (x, y,
    length, width, yaw in the ego frame) of ``classes`` (n,); ``rng`` draws the noise."""
    index = ground_classes(geo, sr, origin, yaw).astype(np.int64)
    colours = GROUND_PALETTE.astype(np.float64)
    face_colours, pixel, face = agent_faces(geo, np.asarray(boxes, np.float64), np.asarray(classes))
    if len(pixel):
        nearest = np.full(len(index), len(face_colours), dtype=np.int64)
        np.minimum.at(nearest, pixel, face)  # faces are numbered near first: the nearest one wins
        hit = nearest < len(face_colours)
        index[hit] = len(colours) + nearest[hit]
        colours = np.concatenate([colours, face_colours])
    palette = np.broadcast_to(colours, (len(CAMERAS), *colours.shape))  # (6, K, 3), per image
    if cfg.noise:
        brightness = rng.normal(0.0, cfg.brightness_std, len(CAMERAS))
        contrast = 1.0 + rng.normal(0.0, cfg.contrast_std, len(CAMERAS))
        palette = (palette - 128.0) * contrast[:, None, None] + 128.0 + brightness[:, None, None]
    palette = np.clip(np.rint(palette), 0, 255).astype(np.int16)
    flat = index.reshape(len(CAMERAS), -1) + (np.arange(len(CAMERAS)) * len(colours))[:, None]
    image = np.stack([palette[..., c].reshape(-1).take(flat) for c in range(3)], axis=1)  # (6, 3, H * W)
    if cfg.noise and cfg.pixel_noise_std > 0:
        levels = _noise_levels(cfg.pixel_noise_std)
        image += levels.take(np.frombuffer(rng.bytes(image.size), np.uint8)).reshape(image.shape)
        np.clip(image, 0, 255, out=image)
    return image.astype(np.uint8).reshape(len(CAMERAS), 3, geo.height, geo.width)


@lru_cache(maxsize=8)
def _noise_levels(std: float) -> np.ndarray:
    """(256,) int16 pixel noise levels: the rounded 256-quantiles (at (k + 0.5) / 256) of normal(0, std)."""
    normal = NormalDist(0.0, std)
    return np.array([round(normal.inv_cdf((k + 0.5) / 256)) for k in range(256)], dtype=np.int16)


def agent_faces(
    geo: CameraGeometry, boxes: np.ndarray, classes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels the agents' boxes cover in the six images: face colours (F, 3) (float RGB), and
    per covered (pixel, face) pair the pixel (K,) (flat index into (6, H, W)) and the face (K,)
    (index into the colours). Faces are numbered by the distance of their box's centre from their
    camera, near first; a face is one side of a box turned towards a camera (the module docstring).

    boxes (n, 5): x, y, length, width, yaw in the ego frame (m, rad); classes (n,) agent classes."""
    if not len(boxes):
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64)
    quads, normals = _box_faces(boxes, np.asarray(AGENT_HEIGHTS)[classes])  # (n, 5, 4, 3), (n, 5, 3)
    eye, rot = geo.cam_to_ego[:, :3, 3], geo.cam_to_ego[:, :3, :3]
    facing = np.einsum("bfk,cbfk->cbf", normals, eye[:, None, None] - quads[None, :, :, 0])
    cam, box, side = np.nonzero(facing > 0)  # (P,) faces turned towards a camera
    distance = np.hypot(*(boxes[box, :2] - eye[cam, :2]).T)
    order = np.lexsort((side, distance))
    cam, box, side = cam[order], box[order], side[order]
    local = np.einsum("pji,pvj->pvi", rot[cam], quads[box, side] - eye[cam, None])  # (P, 4, 3) camera frame
    uv, valid = _project_clipped(local, geo.intrinsics[0])
    lines, keep = _edge_lines(uv, valid)
    poly, pixel = _covered(lines, _rows(uv, valid, keep, geo.height), cam, geo)
    shade = AGENT_PALETTE[classes[box]].astype(np.float64) * FACE_SHADES[side, None]
    return np.minimum(shade, 255.0), pixel, poly


def _box_faces(boxes: np.ndarray, heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The faces of upright boxes (n, 5) on the ground, ``heights`` (n,) tall: corner quads
    (n, 5, 4, 3) and outward unit normals (n, 5, 3), faces in :data:`FACE_NAMES` order."""
    x, y, length, width, yaw = boxes.T
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    lx, ly = _CORNERS[:, 0] * length[:, None], _CORNERS[:, 1] * width[:, None]  # (n, 4)
    gx, gy = x[:, None] + c * lx - s * ly, y[:, None] + s * lx + c * ly
    ground = np.stack([gx, gy, np.zeros_like(gx)], -1)
    top = ground.copy()
    top[..., 2] = heights[:, None]
    corners = np.concatenate([ground, top], axis=1)  # (n, 8, 3)
    c, s, zero = c[:, 0], s[:, 0], np.zeros(len(boxes))
    normals = np.stack(
        [
            np.stack([-s, c, zero], -1),  # left
            np.stack([-c, -s, zero], -1),  # back
            np.stack([s, -c, zero], -1),  # right
            np.stack([c, s, zero], -1),  # front
            np.stack([zero, zero, zero + 1.0], -1),  # top
        ],
        axis=1,
    )
    return corners[:, _FACES], normals


def _project_clipped(local: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quads (P, 4, 3) in the camera frame clipped to z >= NEAR_M (Sutherland-Hodgman against one
    plane: up to 8 vertex slots, in order) and projected: pixels (P, 8, 2) and valid (P, 8) bool."""
    nxt = np.roll(local, -1, axis=1)
    za, zb = local[..., 2], nxt[..., 2]
    ina, inb = za >= NEAR_M, zb >= NEAR_M
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip((NEAR_M - za) / (zb - za), 0.0, 1.0)
    cut = local + t[..., None] * (nxt - local)
    slots = np.stack([local, cut], axis=2).reshape(len(local), 8, 3)  # vertex k, then its edge's cut
    valid = np.stack([ina, ina != inb], axis=2).reshape(len(local), 8)
    z = np.maximum(slots[..., 2], NEAR_M)
    uv = np.stack([k[0, 0] * slots[..., 0] / z + k[0, 2], k[1, 1] * slots[..., 1] / z + k[1, 2]], -1)
    return uv, valid


def _edge_lines(uv: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per polygon (the valid slots of uv (P, 8, 2), in order) its edge lines (P, E, 3), E the most
    vertices of any: (a, b, c), a pixel (u, v) is inside where a u + b v + c >= 0 for every edge
    (the vertices are compacted and padded with the last one: the padding adds degenerate edges
    (0, 0, 0)); and keep (P,) bool: the polygon has 3 vertices or more and an area."""
    n = valid.sum(1)
    e = max(int(n.max(initial=0)), 3)
    order = np.argsort(~valid, axis=1, kind="stable")
    slot = np.minimum(np.arange(e)[None], np.maximum(n - 1, 0)[:, None])
    pts = np.take_along_axis(uv, np.take_along_axis(order, slot, axis=1)[..., None], axis=1)
    a, b = pts, np.roll(pts, -1, axis=1)
    area = (a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1]).sum(1) / 2  # > 0: counter-clockwise in (u, v)
    du, dv = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    lines = np.stack([-dv, du, dv * a[..., 0] - du * a[..., 1]], -1) * np.sign(area)[:, None, None]
    return lines, (n >= 3) & (np.abs(area) > 1e-9)


def _rows(uv: np.ndarray, valid: np.ndarray, keep: np.ndarray, height: int) -> np.ndarray:
    """Per polygon (P,) the image rows [start, stop) (P, 2) int whose pixel centres lie within its
    vertical extent; empty for a polygon not kept."""
    lo = np.where(valid, uv[..., 1], np.inf).min(1)
    hi = np.where(valid, uv[..., 1], -np.inf).max(1)
    start = np.clip(np.ceil(lo - 0.5), 0, height).astype(np.int64)
    stop = np.clip(np.floor(hi - 0.5) + 1, 0, height).astype(np.int64)
    return np.stack([start, np.where(keep, np.maximum(stop, start), start)], 1)


def _covered(
    lines: np.ndarray, rows: np.ndarray, cam: np.ndarray, geo: CameraGeometry
) -> tuple[np.ndarray, np.ndarray]:
    """The pixels whose centre passes every half-plane test of its polygon's edge lines (P, E, 3),
    solved row by row of the polygon's ``rows`` (P, 2) for the span of columns: per covered pixel
    its polygon (K,) and the pixel (K,) (flat index into (6, H, W) of the polygon's camera ``cam``
    (P,))."""
    heights = rows[:, 1] - rows[:, 0]
    k, _ = gather_ranges(np.zeros_like(heights), heights)
    poly = np.repeat(np.arange(len(rows)), heights)
    row = rows[poly, 0] + k  # (R,) one per (polygon, row)
    a, b, c = lines[poly, :, 0], lines[poly, :, 1], lines[poly, :, 2]  # (R, E)
    rhs = -(b * (row + 0.5)[:, None] + c)  # a u >= rhs inside
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = rhs / a
    lo = np.where(a > 0, bound, -np.inf).max(1)
    hi = np.where(a < 0, bound, np.inf).min(1)
    start = np.clip(np.ceil(lo - 0.5), 0, geo.width).astype(np.int64)
    stop = np.clip(np.floor(hi - 0.5) + 1, 0, geo.width).astype(np.int64)
    stop = np.where(((a == 0) & (rhs > 0)).any(1), start, np.maximum(stop, start))  # a level edge's far side
    first = cam[poly] * geo.pixels + row * geo.width
    pixel, _ = gather_ranges(first + start, first + stop)
    return np.repeat(poly, stop - start), pixel


def camera_keys(
    geo: CameraGeometry,
    sr: StaticRaster,
    origin: np.ndarray,
    yaw: float,
    boxes: np.ndarray,
    classes: np.ndarray,
    cfg: CameraConfig,
    rng: np.random.Generator,
) -> dict[str, np.ndarray]:
    """The Sample's camera keys at the ego pose (see :func:`render_cameras`): ``cam_images``
    (6, 3, H, W) uint8, ``cam_intrinsics`` (6, 3, 3) float32 (pixels), ``cam_to_ego`` (6, 4, 4)
    float32 (camera frame -> the ego frame at t0, m)."""
    return {
        "cam_images": render_cameras(geo, sr, origin, yaw, boxes, classes, cfg, rng),
        "cam_intrinsics": geo.intrinsics.astype(np.float32),
        "cam_to_ego": geo.cam_to_ego.astype(np.float32),
    }
