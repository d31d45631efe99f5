"""One synthetic scene's records: its log, samples, calibrated sensors, sample data with their ego
poses, annotations and instances."""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np

from ntt.frames import STEPS_PER_KEYFRAME, wrap_angle
from ntt.scenario.nuscenes.synthetic.poses import (
    between,
    ego_at,
    matrix_quaternion,
    scene_steps,
    yaw_quaternion,
)
from ntt.scenario.nuscenes.synthetic.sensors import (
    LIDAR_PERIODS_PER_KEYFRAME,
    LIDAR_TRANSLATION,
    LIDAR_YAW,
    MOUNTS,
    camera_intrinsic,
    camera_rotation,
)
from ntt.scenario.nuscenes.synthetic.tables import ANNOTATION_VISIBILITY, Tables, link, make_token
from ntt.scenario.nuscenes.tracks import LIDAR
from ntt.scenario.schema import Scenario
from ntt.vocabulary import AGENT_HEIGHTS

LOCATIONS = {  # the four nuScenes map locations -> the UTC offset (hours) of their logs' names
    "boston-seaport": -4,
    "singapore-onenorth": 8,
    "singapore-hollandvillage": 8,
    "singapore-queenstown": 8,
}
VEHICLE_NAME = "n015"
ANNOTATION_RADIUS = 60.0  # m from the ego centre
LIDAR_POINTS_AT_1M = 2000  # num_lidar_pts = this / (1 + distance), at least 1


class SceneRecords:
    """One scene's records: log, calibrated sensors, samples, sample data with their ego poses,
    annotations and instances."""

    def __init__(
        self, name: str, scenario: Scenario, offset: np.ndarray, key_utimes: np.ndarray, location: str
    ):
        self.name, self.scenario, self.offset, self.key_utimes = name, scenario, offset, key_utimes
        self.location = location
        self.token = make_token(name, "scene")
        self.sample_tokens = [make_token(name, "sample", k) for k in range(len(key_utimes))]
        self.instance_agent: dict[str, int] = {}
        tz = timezone(timedelta(hours=LOCATIONS[location]))
        start = datetime.fromtimestamp(int(key_utimes[0]) * 1e-6, tz)
        self.logfile = f"{VEHICLE_NAME}-{start:%Y-%m-%d-%H-%M-%S}{start:%z}"
        self.date = f"{start:%Y-%m-%d}"

    def write(
        self,
        root: Path,
        tables: Tables,
        sensors: dict[str, str],
        categories: dict[int, str],
        images: dict[str, bytes],
        image_size: tuple[int, int],
    ) -> None:
        log = tables.add(
            "log",
            make_token(self.name, "log"),
            logfile=self.logfile,
            vehicle=VEHICLE_NAME,
            date_captured=self.date,
            location=self.location,
        )
        samples = [
            {"token": t, "timestamp": int(u), "scene_token": self.token}
            for t, u in zip(self.sample_tokens, self.key_utimes, strict=True)
        ]
        tables.rows["sample"] += link(samples)
        self._lidar(tables, self._calibrate(tables, LIDAR, sensors[LIDAR], image_size))
        for channel, image in images.items():
            calibration = self._calibrate(tables, channel, sensors[channel], image_size)
            self._camera(root, tables, channel, calibration, image, image_size)
        self._annotations(tables, categories)
        description = f"Synthetic scene from {self.scenario.scenario_id}"
        tables.add(
            "scene",
            self.token,
            name=self.name,
            description=description,
            log_token=log,
            nbr_samples=len(samples),
            first_sample_token=self.sample_tokens[0],
            last_sample_token=self.sample_tokens[-1],
        )

    def _calibrate(self, tables: Tables, channel: str, sensor: str, image_size: tuple[int, int]) -> str:
        token = make_token(self.name, "calibrated_sensor", channel)
        if channel == LIDAR:
            return tables.add(
                "calibrated_sensor",
                token,
                sensor_token=sensor,
                translation=list(LIDAR_TRANSLATION),
                rotation=yaw_quaternion(LIDAR_YAW),
                camera_intrinsic=[],
            )
        mount = MOUNTS[channel]
        return tables.add(
            "calibrated_sensor",
            token,
            sensor_token=sensor,
            translation=list(mount.translation),
            rotation=matrix_quaternion(camera_rotation(mount.yaw)),
            camera_intrinsic=camera_intrinsic(image_size),
        )

    def _sample_data(
        self,
        tables: Tables,
        channel: str,
        frames: list[tuple[int, int, bool]],
        fields: Callable[[str, int, bool], dict],
    ) -> None:
        """A channel's chain of sample data, frames (timestamp, sample index, is key frame) in time
        order, each with its ego pose (same token)."""
        utimes = np.array([u for u, _, _ in frames], dtype=np.int64)
        xy, yaw = ego_at(self.scenario.ego, scene_steps(utimes, self.key_utimes), self.offset)
        records = []
        for (utime, k, key), p, h in zip(frames, xy, yaw, strict=True):
            token = make_token(self.name, channel, utime)
            tables.add(
                "ego_pose",
                token,
                timestamp=utime,
                rotation=yaw_quaternion(float(wrap_angle(h))),
                translation=[float(p[0]), float(p[1]), 0.0],
            )
            records.append(
                {
                    "token": token,
                    "sample_token": self.sample_tokens[k],
                    "ego_pose_token": token,
                    "timestamp": utime,
                    "is_key_frame": key,
                    **fields(channel, utime, key),
                }
            )
        tables.rows["sample_data"] += link(records)

    def _lidar(self, tables: Tables, calibration: str) -> None:
        frames = []
        for k, (t0, t1) in enumerate(zip(self.key_utimes[:-1], self.key_utimes[1:], strict=True)):
            frames.append((int(t0), k, True))
            frames += [(u, k + 1, False) for u in between(int(t0), int(t1), LIDAR_PERIODS_PER_KEYFRAME)]
        frames.append((int(self.key_utimes[-1]), len(self.key_utimes) - 1, True))

        def fields(channel: str, utime: int, key: bool) -> dict:
            folder = "samples" if key else "sweeps"
            return {
                "calibrated_sensor_token": calibration,
                "fileformat": "pcd",
                "height": 0,
                "width": 0,
                "filename": f"{folder}/{channel}/{self.logfile}__{channel}__{utime}.pcd.bin",
            }

        self._sample_data(tables, LIDAR, frames, fields)

    def _camera(
        self,
        root: Path,
        tables: Tables,
        channel: str,
        calibration: str,
        image: bytes,
        image_size: tuple[int, int],
    ) -> None:
        delay = MOUNTS[channel].delay_us
        frames = [(int(u) + delay, k, True) for k, u in enumerate(self.key_utimes)]
        (root / "samples" / channel).mkdir(parents=True, exist_ok=True)

        def fields(channel: str, utime: int, key: bool) -> dict:
            filename = f"samples/{channel}/{self.logfile}__{channel}__{utime}.jpg"
            (root / filename).write_bytes(image)
            return {
                "calibrated_sensor_token": calibration,
                "fileformat": "jpg",
                "width": image_size[0],
                "height": image_size[1],
                "filename": filename,
            }

        self._sample_data(tables, channel, frames, fields)

    def _annotations(self, tables: Tables, categories: dict[int, str]) -> None:
        """Annotations of the agents near the ego at the key frames, one instance per run."""
        agents, ego = self.scenario.agents, self.scenario.ego
        steps = np.arange(len(self.key_utimes)) * STEPS_PER_KEYFRAME
        distance = np.linalg.norm(agents.xy[:, steps] - ego.xy[None, steps], axis=-1)  # (A, K)
        seen = agents.valid[:, steps] & (distance <= ANNOTATION_RADIUS)
        valid = agents.valid  # (A, T)
        bridged = (
            valid[:, : steps[-1]].reshape(len(valid), -1, STEPS_PER_KEYFRAME).all(-1) & valid[:, steps[1:]]
        )
        for a in range(agents.num_agents):
            cls = int(agents.cls[a])
            size = [float(agents.width[a]), float(agents.length[a]), AGENT_HEIGHTS[cls]]
            for k0, k1 in _runs(seen[a], bridged[a]):
                instance = make_token(self.name, "instance", a, k0)
                records = []
                for k in range(k0, k1):
                    x, y = agents.xy[a, steps[k]] + self.offset
                    records.append(
                        {
                            "token": make_token(self.name, "sample_annotation", a, k),
                            "sample_token": self.sample_tokens[k],
                            "instance_token": instance,
                            "visibility_token": ANNOTATION_VISIBILITY,
                            "attribute_tokens": [],
                            "translation": [float(x), float(y), size[2] / 2],
                            "size": size,
                            "rotation": yaw_quaternion(float(agents.yaw[a, steps[k]])),
                            "num_lidar_pts": max(1, int(LIDAR_POINTS_AT_1M / (1.0 + distance[a, k]))),
                            "num_radar_pts": 0,
                        }
                    )
                tables.rows["sample_annotation"] += link(records)
                tables.add(
                    "instance",
                    instance,
                    category_token=categories[cls],
                    nbr_annotations=len(records),
                    first_annotation_token=records[0]["token"],
                    last_annotation_token=records[-1]["token"],
                )
                self.instance_agent[instance] = a


def _runs(seen: np.ndarray, bridged: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) key frame ranges of the runs of ``seen`` (K,) that ``bridged`` (K - 1,) links
    (True: the agent is valid at every step from key frame k to k + 1)."""
    linked = np.concatenate([[False], seen[:-1] & seen[1:] & bridged, [False]])
    starts = np.flatnonzero(seen & ~linked[:-1])
    stops = np.flatnonzero(seen & ~linked[1:]) + 1
    return list(zip(starts.tolist(), stops.tolist(), strict=True))
