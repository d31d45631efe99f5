"""The six surround cameras, written once: channels, mounts, the camera frame, intrinsics, projection.

The ground floor beside :mod:`ntt.frames` (it imports only :mod:`ntt.frames` and
:mod:`ntt.vocabulary`): the nuScenes reader, the synthetic nuScenes writer and the sample
builder's camera renderer take these facts from here.

Vehicle frame
    nuScenes' ``ego_pose`` frame: origin on the ground below the **rear axle**, x forward, y left,
    z up, meters. The Sample's ego frame (:mod:`ntt.frames`) has its origin at the ego box centre,
    :data:`REAR_AXLE_TO_CENTRE` m ahead of the rear axle (same axes, same ground z = 0).
Camera frame (OpenCV / nuScenes)
    Origin at the camera's optical centre, x right, y down, z forward along the optical axis.
Pixels
    Continuous image coordinates (u, v) in pixels, u rightwards, v downwards; pixel (row i,
    column j) covers u in [j, j + 1), v in [i, i + 1), its centre at (j + 0.5, i + 0.5). The
    pinhole model: (u, v, 1) ~ K (x, y, z) of a camera-frame point, depth z > 0 in front.
Mounts
    nuScenes-like placement (the Renault Zoe's rig, rounded): translations of the optical
    centres in the vehicle frame (m) and optical-axis yaws about +z (0 = forward, counter-
    clockwise, so a positive yaw looks left); every camera level (no pitch, no roll). All six
    share the front camera's focal length per image width, so each sees a horizontal field of
    view of 2 atan(1 / (2 FOCAL_PER_WIDTH)) = 64.6 deg: neighbouring fields overlap by about
    10 deg, except behind, where a wedge of about 5 deg between each back side camera and
    CAM_BACK (azimuths 142.3 .. 147.7 deg on either side) is seen by none.
"""

from __future__ import annotations

import numpy as np

from ntt.vocabulary import EGO_LENGTH

# The six channels in nuScenes order (the order of every per-camera array).
CAMERAS = ("CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_BACK_RIGHT")
# Optical centres in the vehicle frame (m, x forward, y left, z up from the ground), per channel.
CAMERA_TRANSLATIONS: tuple[tuple[float, float, float], ...] = (
    (1.70, 0.016, 1.51),  # CAM_FRONT
    (1.55, -0.49, 1.50),  # CAM_FRONT_RIGHT
    (1.52, 0.49, 1.51),  # CAM_FRONT_LEFT
    (0.03, 0.0, 1.58),  # CAM_BACK
    (1.04, 0.48, 1.56),  # CAM_BACK_LEFT
    (1.03, -0.48, 1.57),  # CAM_BACK_RIGHT
)
# Optical-axis yaws (deg, about +z, 0 = vehicle forward, counter-clockwise), per channel.
CAMERA_YAWS_DEG = (0.0, -55.0, 55.0, 180.0, 110.0, -110.0)
CAMERA_YAWS = tuple(float(y) for y in np.deg2rad(CAMERA_YAWS_DEG))  # the same in radians

# The camera frame's axes (columns: camera x right, y down, z forward) in the vehicle frame of a
# camera looking straight ahead (yaw 0).
CAMERA_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
FOCAL_PER_WIDTH = 1266.417 / 1600  # the nuScenes front camera's focal length (pixels) per image width

# The Renault Zoe of nuScenes: length 4.084 m (EGO_LENGTH), wheelbase 2.588 m, rear overhang 0.657 m.
ZOE_REAR_OVERHANG = 0.657
REAR_AXLE_TO_CENTRE = EGO_LENGTH / 2 - ZOE_REAR_OVERHANG  # 1.385 m along the heading, rear axle -> centre


def camera_rotation(yaw: float) -> np.ndarray:
    """(3, 3) camera frame (x right, y down, z forward along the optical axis) -> vehicle frame of
    a level camera whose optical axis has ``yaw`` (rad, 0 = forward, counter-clockwise)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ CAMERA_AXES


def camera_intrinsic(width: int, height: int) -> np.ndarray:
    """(3, 3) pinhole matrix (pixels) of a ``width`` x ``height`` image: focal length
    FOCAL_PER_WIDTH * width on both axes, the principal point at the image centre (width / 2,
    height / 2) in the continuous pixel coordinates of the module docstring."""
    f = FOCAL_PER_WIDTH * width
    return np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])


def camera_to_vehicle() -> np.ndarray:
    """(6, 4, 4) rigid transforms camera frame -> vehicle frame (rear axle), per channel."""
    out = np.tile(np.eye(4), (len(CAMERAS), 1, 1))
    out[:, :3, :3] = [camera_rotation(yaw) for yaw in CAMERA_YAWS]
    out[:, :3, 3] = CAMERA_TRANSLATIONS
    return out


def project(points_vehicle: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project vehicle-frame points (N, 3) (m) into the six ``width`` x ``height`` cameras.

    Returns pixels (6, N, 2) (u, v continuous pixel coordinates; meaningless where depth <= 0),
    depth (6, N) (m along each optical axis, the camera-frame z) and in_view (6, N) bool: in
    front of the camera (depth > 0) and inside the image (0 <= u < width, 0 <= v < height)."""
    p = np.asarray(points_vehicle, dtype=np.float64).reshape(-1, 3)
    to_vehicle = camera_to_vehicle()
    rot, t = to_vehicle[:, :3, :3], to_vehicle[:, :3, 3]
    cam = np.einsum("cji,cnj->cni", rot, p[None] - t[:, None])  # R^T (p - t): vehicle -> camera
    depth = cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uvw = cam @ camera_intrinsic(width, height).T
        pixels = uvw[..., :2] / uvw[..., 2:]
    u, v = pixels[..., 0], pixels[..., 1]
    in_view = (depth > 0) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    return pixels, depth, in_view
