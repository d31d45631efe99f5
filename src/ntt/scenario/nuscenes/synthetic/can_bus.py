"""The CAN bus files of a synthetic scene: ``<scene>_pose.json`` (50 Hz), ``_route.json`` and
``_meta.json``, in the layout that nuscenes-devkit's ``NuScenesCanBus`` reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ntt.frames import wrap_angle
from ntt.scenario.nuscenes.synthetic.poses import at_steps, can_signals, ego_at, scene_steps, yaw_quaternion
from ntt.scenario.schema import Scenario

CAN_POSE_PERIOD_US = 20_000  # CAN bus pose messages at 50 Hz


def write_can_bus(
    folder: Path, name: str, scenario: Scenario, offset: np.ndarray, key_utimes: np.ndarray
) -> None:
    """pose (50 Hz over the key frames' span), route and meta messages of one scene."""
    utimes = np.arange(key_utimes[0], key_utimes[-1] + 1, CAN_POSE_PERIOD_US)
    steps = scene_steps(utimes, key_utimes)
    xy, yaw = ego_at(scenario.ego, steps, offset)
    signals = at_steps(can_signals(scenario.ego, scenario.dt), steps)
    pose = [
        {
            "utime": int(u),
            "pos": [float(p[0]), float(p[1]), 0.0],
            "orientation": yaw_quaternion(float(wrap_angle(h))),
            "vel": [float(s[0]), float(s[1]), 0.0],
            "accel": [float(s[2]), float(s[3]), 0.0],
            "rotation_rate": [0.0, 0.0, float(s[4])],
        }
        for u, p, h, s in zip(utimes, xy, yaw, signals, strict=True)
    ]
    route = (scenario.route.polyline.reshape(-1, 2) + offset).tolist()
    meta = {
        "pose": {
            "num_messages": len(pose),
            "frequency_hz": 1e6 / CAN_POSE_PERIOD_US,
            "first_utime": pose[0]["utime"],
            "last_utime": pose[-1]["utime"],
        }
    }
    folder.mkdir(parents=True, exist_ok=True)
    for message, content in (("pose", pose), ("route", route), ("meta", meta)):
        (folder / f"{name}_{message}.json").write_text(json.dumps(content))
