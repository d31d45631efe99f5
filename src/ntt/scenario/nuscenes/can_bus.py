"""The CAN bus expansion of a scene: the measured ego status and the baseline route.

Ego status (**EGO STATUS, LEAK**)
    From the ``pose`` messages (50 Hz, vehicle frame): speed = ``vel[0]``, acceleration =
    ``accel[0]``, yaw rate = ``rotation_rate[2]``. At each step, the last message at or before
    the step's time (the first message before the first one), as VAD reads the CAN bus for a
    sample. Speed and acceleration are along the vehicle's heading.
Route
    The ``route`` message: the baseline route of the log as [x, y] points of the global frame
    (the devkit lists the scenes where it is misaligned with the drive: ``route_blacklist``).

A scene without CAN bus data (the devkit's ``can_blacklist``, or no files) has neither: the
reader falls back to the pose estimate of the status and flags it (``ego_status_source``).
"""

from __future__ import annotations

import os

import numpy as np


def _scene_number(name: str) -> int:
    return int(name[-4:])


def can_bus_missing(can_bus, scene_name: str, message: str) -> str | None:
    """Why the CAN bus has no ``message`` for the scene (None: it has)."""
    if can_bus is None:
        return "the data root has no can_bus/ folder"
    if _scene_number(scene_name) in can_bus.can_blacklist:
        return "the devkit lists the scene without CAN bus data"
    path = os.path.join(can_bus.can_dir, f"{scene_name}_{message}.json")
    return None if os.path.isfile(path) else f"no file {path}"


def ego_status(can_bus, scene_name: str, times: np.ndarray) -> np.ndarray:
    """(T, 3) speed (m/s), acceleration (m/s^2), yaw rate (rad/s) at ``times`` (T,) s: EGO STATUS (LEAK)."""
    messages = can_bus.get_messages(scene_name, "pose", print_warnings=False)
    utime = np.array([m["utime"] for m in messages], dtype=np.float64) * 1e-6
    values = np.array(
        [[m["vel"][0], m["accel"][0], m["rotation_rate"][2]] for m in messages], dtype=np.float64
    )
    order = np.argsort(utime, kind="stable")
    utime, values = utime[order], values[order]
    at = np.clip(np.searchsorted(utime, times + 1e-7, side="right") - 1, 0, len(utime) - 1)
    return values[at]


def baseline_route(can_bus, scene_name: str) -> tuple[np.ndarray, bool]:
    """The route message (R, 2) of the global frame, and whether the devkit lists it as misaligned."""
    route = np.asarray(can_bus.get_messages(scene_name, "route", print_warnings=False), dtype=np.float64)
    return route.reshape(-1, route.shape[-1])[:, :2], _scene_number(scene_name) in can_bus.route_blacklist
