"""The sensor rig of a synthetic scene in the vehicle frame (x forward, y left, z up): the top LiDAR
and the six cameras (placement, image delay, rotation, intrinsics)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.scenario.nuscenes.cameras import CAMERAS

LIDAR_TRANSLATION = (0.943713, 0.0, 1.84023)  # m in the vehicle frame
LIDAR_YAW = -np.pi / 2  # LiDAR y = vehicle forward, x = vehicle right
LIDAR_PERIODS_PER_KEYFRAME = 10  # LIDAR_TOP at 20 Hz


@dataclass(frozen=True)
class CameraMount:
    """A camera in the vehicle frame: position (m), yaw of its optical axis (rad, 0 = forward,
    counter-clockwise) and the delay of its images after the LiDAR key frame (microseconds,
    negative: before)."""

    translation: tuple[float, float, float]
    yaw: float
    delay_us: int


MOUNTS = dict(  # per channel (ntt.scenario.nuscenes.cameras.CAMERAS): nuScenes-like placement
    zip(
        CAMERAS,
        (
            CameraMount((1.70, 0.016, 1.51), np.deg2rad(0.0), 2_000),  # CAM_FRONT
            CameraMount((1.55, -0.49, 1.50), np.deg2rad(-55.0), 6_000),  # CAM_FRONT_RIGHT
            CameraMount((1.52, 0.49, 1.51), np.deg2rad(55.0), -4_000),  # CAM_FRONT_LEFT
            CameraMount((0.03, 0.0, 1.58), np.deg2rad(180.0), -12_000),  # CAM_BACK
            CameraMount((1.04, 0.48, 1.56), np.deg2rad(110.0), -8_000),  # CAM_BACK_LEFT
            CameraMount((1.03, -0.48, 1.57), np.deg2rad(-110.0), 10_000),  # CAM_BACK_RIGHT
        ),
        strict=True,
    )
)
# The camera frame's axes in the vehicle frame of a forward camera (columns): x right, y down, z forward.
CAMERA_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
FOCAL_PER_WIDTH = 1266.417 / 1600  # the nuScenes front camera's focal length (pixels) per image width


def camera_rotation(yaw: float) -> np.ndarray:
    """(3, 3) camera frame (x right, y down, z forward along the optical axis) -> vehicle frame."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ CAMERA_AXES


def camera_intrinsic(image_size: tuple[int, int]) -> list[list[float]]:
    """3x3 pinhole matrix (pixels) of an image (width, height): the principal point at its centre."""
    width, height = image_size
    f = FOCAL_PER_WIDTH * width
    return [[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]]
