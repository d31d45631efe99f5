"""The six surround cameras of a scene's key frames -> :class:`ntt.scenario.schema.CameraRig`.

Per key frame and camera: the image file (absolute path; never decoded here), the pinhole
intrinsics (``calibrated_sensor.camera_intrinsic``), sensor -> vehicle (the camera's
``calibrated_sensor``) and vehicle -> global (the ``ego_pose`` of the image's own sample data,
taken at the image's time, not the LiDAR's) as 4 x 4 rigid transforms. :func:`load_image`
decodes one file when a model asks for it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ntt.camera_rig import CAMERAS
from ntt.scenario.schema import CameraRig


def rigid(translation: list[float], rotation: list[float]) -> np.ndarray:
    """(4, 4) the transform of a nuScenes record's translation (3,) and quaternion [w, x, y, z]."""
    from pyquaternion import Quaternion

    out = np.eye(4)
    out[:3, :3] = Quaternion(rotation).rotation_matrix
    out[:3, 3] = translation
    return out


def camera_rig(nusc, dataroot: Path, sample_tokens: list[str], steps: np.ndarray) -> CameraRig | None:
    """The rig of the key frames (``sample_tokens`` at scenario ``steps``); None where a key frame
    lacks one of the six cameras."""
    paths, intrinsics, sensor2ego, ego2global = [], [], [], []
    for token in sample_tokens:
        data = nusc.get("sample", token)["data"]
        if any(c not in data for c in CAMERAS):
            return None
        row_paths, row_k, row_s, row_e = [], [], [], []
        for channel in CAMERAS:
            sd = nusc.get("sample_data", data[channel])
            cs = nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])
            pose = nusc.get("ego_pose", sd["ego_pose_token"])
            row_paths.append(str((dataroot / sd["filename"]).resolve()))
            row_k.append(np.asarray(cs["camera_intrinsic"], dtype=np.float64))
            row_s.append(rigid(cs["translation"], cs["rotation"]))
            row_e.append(rigid(pose["translation"], pose["rotation"]))
        paths.append(row_paths)
        intrinsics.append(row_k)
        sensor2ego.append(row_s)
        ego2global.append(row_e)
    return CameraRig(
        channels=CAMERAS,
        steps=np.asarray(steps, dtype=np.int64),
        paths=paths,
        intrinsics=np.array(intrinsics),
        sensor2ego=np.array(sensor2ego),
        ego2global=np.array(ego2global),
    )


def load_image(path: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB of one image file."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))
