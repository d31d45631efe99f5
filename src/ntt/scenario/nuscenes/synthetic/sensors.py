"""The sensor rig of a synthetic scene in the vehicle frame (x forward, y left, z up): the top LiDAR
and the six cameras (placement, rotation and intrinsics from :mod:`ntt.camera_rig`; image delay)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.camera_rig import CAMERA_TRANSLATIONS, CAMERA_YAWS, CAMERAS, camera_rotation
from ntt.camera_rig import camera_intrinsic as rig_intrinsic

__all__ = [
    "LIDAR_PERIODS_PER_KEYFRAME",
    "LIDAR_TRANSLATION",
    "LIDAR_YAW",
    "MOUNTS",
    "CameraMount",
    "camera_intrinsic",
    "camera_rotation",
]

LIDAR_TRANSLATION = (0.943713, 0.0, 1.84023)  # m in the vehicle frame
LIDAR_YAW = -np.pi / 2  # LiDAR y = vehicle forward, x = vehicle right
LIDAR_PERIODS_PER_KEYFRAME = 10  # LIDAR_TOP at 20 Hz
# Per channel (CAMERAS order): the delay of a camera's images after the LiDAR key frame (microseconds).
CAMERA_DELAYS_US = (2_000, 6_000, -4_000, -12_000, -8_000, 10_000)


@dataclass(frozen=True)
class CameraMount:
    """A camera in the vehicle frame: position (m), yaw of its optical axis (rad, 0 = forward,
    counter-clockwise) and the delay of its images after the LiDAR key frame (microseconds,
    negative: before)."""

    translation: tuple[float, float, float]
    yaw: float
    delay_us: int


MOUNTS = {  # per channel: the rig's placement (ntt.camera_rig) and this writer's image delays
    channel: CameraMount(translation, yaw, delay)
    for channel, translation, yaw, delay in zip(
        CAMERAS, CAMERA_TRANSLATIONS, CAMERA_YAWS, CAMERA_DELAYS_US, strict=True
    )
}


def camera_intrinsic(image_size: tuple[int, int]) -> list[list[float]]:
    """The ``calibrated_sensor.camera_intrinsic`` record (nested lists, pixels) of an image
    (width, height): :func:`ntt.camera_rig.camera_intrinsic`."""
    return rig_intrinsic(*image_size).tolist()
