"""A nuScenes scene's time grid, ego track and agent tracks (global frame, meters, radians).

Time grid
    nuScenes has key frames (samples) at about 2 Hz, not exactly 0.5 s apart. Scenario step 5k is
    key frame k exactly; the 4 steps between key frames k and k+1 split that interval evenly
    (step 5k + j at t_k + j (t_{k+1} - t_k) / 5), so dt is 0.1 s up to the key frames' jitter and
    every sample's ground truth is the annotated key frame itself, as VAD evaluates it.
Ego
    The ego poses of the LIDAR_TOP sample data (20 Hz: key frames and the sweeps between them),
    interpolated at the grid's times (position linearly, heading on the unwrapped angle). The
    track point is ``reference``: ``lidar`` (default: the LIDAR_TOP origin on the ground, the
    point whose trajectory VAD plans and scores) or ``rear_axle`` (the devkit's ego pose). The
    heading is the vehicle's either way (x forward, y left: the LiDAR's own axes are turned by
    -90 deg, which no metric sees). Velocity: the track's time derivative.
Agents
    One track per ``instance`` annotated in the scene, of the 10 detection classes (by the
    devkit's ``category_to_detection_name``; others are counted in ``meta["ignored_tracks"]``):
    valid at its annotated key frames and between two consecutive ones (interpolated as the ego);
    size from ``size`` in the devkit's **w, l, h** order (length = l, width = w, their median);
    heading = the yaw of the ``rotation`` quaternion; velocity = the devkit's ``box_velocity``
    (centred differences of the annotations), 0 where it has none (an instance annotated once:
    ``meta["agent_velocity_unknown"]`` counts those annotations).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from ntt.frames import STEPS_PER_KEYFRAME
from ntt.scenario.schema import EgoTrack, Tracks
from ntt.vocabulary import CYCLIST, EGO_LENGTH, EGO_WIDTH, OBSTACLE, PEDESTRIAN, VEHICLE

REFERENCES = ("lidar", "rear_axle")
LIDAR = "LIDAR_TOP"
DETECTION_CLASSES = {  # nuScenes detection class -> ntt agent class
    "car": VEHICLE,
    "truck": VEHICLE,
    "bus": VEHICLE,
    "trailer": VEHICLE,
    "construction_vehicle": VEHICLE,
    "pedestrian": PEDESTRIAN,
    "motorcycle": CYCLIST,
    "bicycle": CYCLIST,
    "barrier": OBSTACLE,
    "traffic_cone": OBSTACLE,
}


def quaternion_yaw(q: list[float] | np.ndarray) -> float:
    """The yaw (rad, about +z, counter-clockwise from +x) of a nuScenes quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in q)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


@dataclass
class TimeGrid:
    """key_times (K,) s of the samples; times (T,) s of the steps, T = 5 (K - 1) + 1."""

    sample_tokens: list[str]
    key_times: np.ndarray
    times: np.ndarray

    @classmethod
    def of_scene(cls, nusc, scene: dict) -> TimeGrid:
        tokens, token = [], scene["first_sample_token"]
        while token:
            tokens.append(token)
            token = nusc.get("sample", token)["next"]
        key = np.array([nusc.get("sample", t)["timestamp"] for t in tokens], dtype=np.float64) * 1e-6
        k = STEPS_PER_KEYFRAME
        frac = np.arange(k) / k
        inner = (key[:-1, None] + frac[None] * np.diff(key)[:, None]).ravel()
        return cls(tokens, key, np.concatenate([inner, key[-1:]]))

    def key_step(self, k: int) -> int:
        return k * STEPS_PER_KEYFRAME


def _interp_poses(times: np.ndarray, at: np.ndarray, xy: np.ndarray, yaw: np.ndarray):
    """Positions (T, 2) and wrapped headings (T,) interpolated at ``times`` from poses at ``at``."""
    uy = np.unwrap(yaw)
    out = np.stack([np.interp(times, at, xy[:, 0]), np.interp(times, at, xy[:, 1])], axis=1)
    heading = np.interp(times, at, uy)
    return out, np.arctan2(np.sin(heading), np.cos(heading))


def _velocity(xy: np.ndarray, times: np.ndarray) -> np.ndarray:
    """d xy / dt (T, 2): central differences on the (uneven) grid, one-sided at the ends."""
    if len(times) < 2:
        return np.zeros_like(xy)
    return np.stack([np.gradient(xy[:, 0], times), np.gradient(xy[:, 1], times)], axis=1)


def lidar_offset(nusc, sample: dict) -> np.ndarray:
    """(2,) the LIDAR_TOP origin in the vehicle frame (x forward, y left), m, of a sample's log."""
    sd = nusc.get("sample_data", sample["data"][LIDAR])
    return np.asarray(nusc.get("calibrated_sensor", sd["calibrated_sensor_token"])["translation"][:2], float)


def ego_track(nusc, grid: TimeGrid, reference: str) -> tuple[EgoTrack, dict]:
    """The ego on the grid (see the module docstring) and its meta (reference, pose count)."""
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    first = nusc.get("sample", grid.sample_tokens[0])
    sd = nusc.get("sample_data", first["data"][LIDAR])
    poses = []
    while sd is not None and sd["timestamp"] * 1e-6 <= grid.key_times[-1] + 1e-6:
        pose = nusc.get("ego_pose", sd["ego_pose_token"])
        poses.append((pose["timestamp"] * 1e-6, *pose["translation"][:2], quaternion_yaw(pose["rotation"])))
        sd = nusc.get("sample_data", sd["next"]) if sd["next"] else None
    at, x, y, yaw = (np.array(c) for c in zip(*poses, strict=True))
    order = np.argsort(at, kind="stable")
    xy, heading = _interp_poses(grid.times, at[order], np.stack([x, y], 1)[order], yaw[order])
    if reference == "lidar":
        off = lidar_offset(nusc, first)
        c, s = np.cos(heading), np.sin(heading)
        xy = xy + np.stack([c * off[0] - s * off[1], s * off[0] + c * off[1]], axis=1)
    ego = EgoTrack(xy=xy, yaw=heading, vel=_velocity(xy, grid.times), length=EGO_LENGTH, width=EGO_WIDTH)
    return ego, {"reference": reference, "ego_poses": len(poses)}


def agent_tracks(nusc, grid: TimeGrid) -> tuple[Tracks, dict]:
    """The scene's agents on the grid (see the module docstring) and their meta counts."""
    from nuscenes.eval.detection.utils import category_to_detection_name

    T, k = len(grid.times), STEPS_PER_KEYFRAME
    per: dict[str, dict] = {}
    ignored, unknown_vel = Counter(), 0
    for kf, token in enumerate(grid.sample_tokens):
        for ann_token in nusc.get("sample", token)["anns"]:
            ann = nusc.get("sample_annotation", ann_token)
            name = category_to_detection_name(ann["category_name"])
            if name not in DETECTION_CLASSES:
                ignored[ann["category_name"]] += 1
                continue
            vel = np.asarray(nusc.box_velocity(ann_token)[:2], dtype=np.float64)
            if not np.isfinite(vel).all():
                vel, unknown_vel = np.zeros(2), unknown_vel + 1
            track = per.setdefault(ann["instance_token"], {"cls": DETECTION_CLASSES[name], "frames": {}})
            track["frames"][kf] = (
                np.asarray(ann["translation"][:2], float),
                quaternion_yaw(ann["rotation"]),
                vel,
                ann["size"],
            )
    A = len(per)
    xy, yaw = np.zeros((A, T, 2)), np.zeros((A, T))
    vel, valid = np.zeros((A, T, 2)), np.zeros((A, T), dtype=bool)
    length, width, cls = np.zeros(A), np.zeros(A), np.zeros(A, dtype=np.int64)
    for a, track in enumerate(per.values()):
        frames = track["frames"]
        kfs = sorted(frames)
        cls[a] = track["cls"]
        width[a] = float(np.median([frames[f][3][0] for f in kfs]))  # size is w, l, h
        length[a] = float(np.median([frames[f][3][1] for f in kfs]))
        for f in kfs:
            s = grid.key_step(f)
            xy[a, s], yaw[a, s], vel[a, s], valid[a, s] = frames[f][0], frames[f][1], frames[f][2], True
            if f + 1 in frames:  # interpolate to the next annotated key frame
                steps = np.arange(s, s + k + 1)
                ends = np.array([s, s + k])
                p = np.stack([frames[f][0], frames[f + 1][0]])
                pxy, pyaw = _interp_poses(
                    grid.times[steps], grid.times[ends], p, np.array([frames[f][1], frames[f + 1][1]])
                )
                xy[a, steps], yaw[a, steps], valid[a, steps] = pxy, pyaw, True
                w = (np.arange(k + 1) / k)[:, None]
                vel[a, steps] = (1 - w) * frames[f][2] + w * frames[f + 1][2]
    tracks = Tracks(xy=xy, yaw=yaw, vel=vel, length=length, width=width, cls=cls, valid=valid, ids=list(per))
    return tracks, {"ignored_tracks": dict(ignored), "agent_velocity_unknown": unknown_vel}
