"""One simulated route as the metrics read it: the ego's states, the agents, the map, the route
and the logged expert over the same T steps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.frames import SIM_DT
from ntt.scenario.procedural.boxes import box_corners
from ntt.scenario.schema import MapData, Route, Tracks
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH

MIN_STEPS = 2  # a drive needs at least one step of motion


@dataclass
class Drive:
    """One route, T steps ``dt`` apart (index 0 = the route's start), global frame.

    ego_xy     (T, 2) box centre, m     ego_yaw (T,) rad     ego_speed (T,) m/s along the heading, >= 0
    agents     Tracks over the same T steps (A agents; ``valid`` (A, T) masks their steps)
    map        MapData: lanes (driving direction), lane_width, lane_successors, lane_road,
               lane_is_connector, drivable polygons
    route      Route: lanes (lane indices in driving order), polyline (R, 2)
    expert_xy  (T, 2) the logged expert's box centre (the progress reference)
    expert_yaw (T,) rad (part of the record; no metric reads it)
    dt         s between steps          ego_length, ego_width  the ego box, m
    """

    ego_xy: np.ndarray
    ego_yaw: np.ndarray
    ego_speed: np.ndarray
    agents: Tracks
    map: MapData
    route: Route
    expert_xy: np.ndarray
    expert_yaw: np.ndarray
    dt: float = SIM_DT
    ego_length: float = EGO_LENGTH
    ego_width: float = EGO_WIDTH

    def __post_init__(self) -> None:
        t = int(np.shape(self.ego_xy)[0]) if np.ndim(self.ego_xy) == 2 else -1
        if t < MIN_STEPS:
            raise ValueError(
                f"Drive.ego_xy must be (T, 2) with T >= {MIN_STEPS}, got shape {np.shape(self.ego_xy)}"
            )
        shapes = {
            "ego_xy": (t, 2),
            "ego_yaw": (t,),
            "ego_speed": (t,),
            "expert_xy": (t, 2),
            "expert_yaw": (t,),
        }
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise ValueError(f"Drive.{name} must have shape {shape}, got {value.shape}")
            if not np.isfinite(value).all():
                raise ValueError(f"Drive.{name} has non-finite values")
            setattr(self, name, value)
        a = self.agents.num_agents
        agent_shapes = {
            "xy": (a, t, 2),
            "yaw": (a, t),
            "vel": (a, t, 2),
            "valid": (a, t),
            "length": (a,),
            "width": (a,),
            "cls": (a,),
        }
        for name, shape in agent_shapes.items():
            got = np.shape(getattr(self.agents, name))
            if got != shape:
                raise ValueError(
                    f"Drive.agents.{name} must have shape {shape} (the drive's {t} steps), got {got}"
                )
        if np.ndim(self.route.polyline) != 2 or len(self.route.polyline) < 2:
            raise ValueError(
                f"Drive.route.polyline must be (R, 2) with R >= 2, got {np.shape(self.route.polyline)}"
            )
        if (self.ego_speed < 0).any():
            raise ValueError("Drive.ego_speed must be >= 0 (the ego does not reverse)")
        if not (self.dt > 0 and self.ego_length > 0 and self.ego_width > 0):
            got = f"{self.dt}, {self.ego_length}, {self.ego_width}"
            raise ValueError(f"Drive.dt, ego_length, ego_width must be > 0, got {got}")

    @property
    def num_steps(self) -> int:
        return int(self.ego_xy.shape[0])

    def ego_corners(self) -> np.ndarray:
        """(T, 4, 2) corners of the ego box: front-left, rear-left, rear-right, front-right."""
        return box_corners(self.ego_xy, self.ego_yaw, np.asarray(self.ego_length), np.asarray(self.ego_width))
