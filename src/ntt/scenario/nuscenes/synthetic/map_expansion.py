"""The map expansion (version 1.3) of synthetic scenes: the procedural maps' lanes, connectors,
dividers, crossings, drivable areas and road segments, merged into one file per location."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy.spatial import ConvexHull

from ntt.geometry import unit_vectors
from ntt.scenario.nuscenes.synthetic.tables import make_token
from ntt.scenario.schema import MapData

MAP_LAYERS = (
    "polygon", "line", "node", "drivable_area", "road_segment", "road_block", "lane", "ped_crossing",
    "walkway", "stop_line", "carpark_area", "road_divider", "lane_divider", "traffic_light", "lane_connector",
)  # fmt: skip
MAP_VERSION = "1.3"
MAP_MARGIN = 200.0  # m around and between the scenes' maps
STRAIGHT_RADIUS = 999.0  # m, the radius of the zero-length arcs of a straight arcline path


def _lane_edges(line: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """The left and right edge (N, 2) of a lane's strip, +-width/2 along the vertex normals."""
    normal = unit_vectors(np.gradient(line, axis=0))[:, ::-1] * np.array([-1.0, 1.0])
    return line + normal * width / 2, line - normal * width / 2


def _arcline_path(line: np.ndarray) -> list[dict]:
    """One straight arcline path (shape LSR, zero-length arcs) per segment of a polyline (N, 2)."""
    paths = []
    for p, q in zip(line[:-1], line[1:], strict=True):
        length = float(np.hypot(*(q - p)))
        if length < 1e-6:
            continue
        yaw = float(np.arctan2(q[1] - p[1], q[0] - p[0]))
        paths.append(
            {
                "start_pose": [float(p[0]), float(p[1]), yaw],
                "end_pose": [float(q[0]), float(q[1]), yaw],
                "shape": "LSR",
                "radius": STRAIGHT_RADIUS,
                "segment_length": [0.0, length, 0.0],
            }
        )
    return paths


class MapExpansion:
    """The layers of one map expansion file, the maps of several scenes merged."""

    def __init__(self) -> None:
        self.layers: dict[str, list[dict]] = {name: [] for name in MAP_LAYERS}
        self.arcline_path_3: dict[str, list[dict]] = {}
        self.connectivity: dict[str, dict[str, list[str]]] = {}
        self._count = 0

    def _new(self, prefix: str, kind: str) -> str:
        self._count += 1
        return make_token(prefix, kind, self._count)

    def nodes(self, prefix: str, points: np.ndarray) -> list[str]:
        tokens = [self._new(prefix, "node") for _ in points]
        self.layers["node"] += [
            {"token": t, "x": float(x), "y": float(y)} for t, (x, y) in zip(tokens, points, strict=True)
        ]
        return tokens

    def line(self, prefix: str, nodes: list[str]) -> str:
        token = self._new(prefix, "line")
        self.layers["line"].append({"token": token, "node_tokens": nodes})
        return token

    def polygon(self, prefix: str, nodes: list[str]) -> str:
        token = self._new(prefix, "polygon")
        self.layers["polygon"].append({"token": token, "exterior_node_tokens": nodes, "holes": []})
        return token

    def add_map(self, prefix: str, m: MapData, offset: np.ndarray) -> list[str]:
        """Add a scene's map translated by ``offset``; the lane tokens (L,)."""
        lanes = [line + offset for line in m.lanes]
        tokens = [make_token(prefix, "lane", i) for i in range(m.num_lanes)]
        predecessors = m.lane_predecessors()
        strips = []
        for i, line in enumerate(lanes):
            left, right = _lane_edges(line, float(m.lane_width[i]))
            strips.append(np.concatenate([left, right]))
            left_nodes, right_nodes = self.nodes(prefix, left), self.nodes(prefix, right)
            polygon = self.polygon(prefix, left_nodes + right_nodes[::-1])
            if m.lane_is_connector[i]:
                self.layers["lane_connector"].append({"token": tokens[i], "polygon_token": polygon})
            else:
                self.layers["lane"].append(
                    {
                        "token": tokens[i],
                        "polygon_token": polygon,
                        "lane_type": "CAR",
                        "from_edge_line_token": self.line(prefix, [left_nodes[0], right_nodes[0]]),
                        "to_edge_line_token": self.line(prefix, [left_nodes[-1], right_nodes[-1]]),
                        "left_lane_divider_segments": _divider_segments(left_nodes, m.lane_left[i] >= 0),
                        "right_lane_divider_segments": _divider_segments(right_nodes, m.lane_right[i] >= 0),
                    }
                )
            self.arcline_path_3[tokens[i]] = _arcline_path(line)
            self.connectivity[tokens[i]] = {
                "incoming": [tokens[j] for j in predecessors[i]],
                "outgoing": [tokens[j] for j in m.lane_successors[i]],
            }
        for divider, solid in zip(m.dividers, m.divider_solid, strict=True):
            nodes = self.nodes(prefix, divider + offset)
            record = {"token": self._new(prefix, "divider"), "line_token": self.line(prefix, nodes)}
            if solid:
                self.layers["road_divider"].append(record)
            else:
                self.layers["lane_divider"].append(
                    {**record, "lane_divider_segments": _divider_segments(nodes, True)}
                )
        for crossing in m.crossings:
            polygon = self.polygon(prefix, self.nodes(prefix, crossing + offset))
            self.layers["ped_crossing"].append(
                {"token": self._new(prefix, "ped_crossing"), "polygon_token": polygon}
            )
        drivable = [p + offset for p in m.drivable]
        areas = []
        for p in drivable:
            areas.append(self._new(prefix, "drivable_area"))
            self.layers["drivable_area"].append(
                {"token": areas[-1], "polygon_tokens": [self.polygon(prefix, self.nodes(prefix, p))]}
            )
        self._road_segments(prefix, m, lanes, strips, drivable, areas)
        return tokens

    def _road_segments(
        self,
        prefix: str,
        m: MapData,
        lanes: list[np.ndarray],
        strips: list[np.ndarray],
        drivable: list[np.ndarray],
        areas: list[str],
    ) -> None:
        """One road segment per road id: the convex hull of its lanes' strips, an intersection where
        it holds a connector, in the drivable area that contains most of its centerline points."""
        shapes = [PolygonPath(p) for p in drivable]
        for road in np.unique(m.lane_road):
            members = np.flatnonzero(m.lane_road == road)
            points = np.concatenate([strips[i] for i in members])
            hull = points[ConvexHull(points).vertices]
            centre = np.concatenate([lanes[i] for i in members])
            inside = [int(s.contains_points(centre).sum()) for s in shapes]
            area = areas[int(np.argmax(inside))] if inside and max(inside) > 0 else ""
            self.layers["road_segment"].append(
                {
                    "token": self._new(prefix, "road_segment"),
                    "polygon_token": self.polygon(prefix, self.nodes(prefix, hull)),
                    "is_intersection": bool(m.lane_is_connector[members].any()),
                    "drivable_area_token": area,
                }
            )

    def write(self, path: Path) -> None:
        xy = np.array([[n["x"], n["y"]] for n in self.layers["node"]]).reshape(-1, 2)
        canvas = (xy.max(0) if len(xy) else np.zeros(2)) + MAP_MARGIN
        content = {
            "version": MAP_VERSION,
            "canvas_edge": [float(canvas[0]), float(canvas[1])],
            **self.layers,
            "arcline_path_3": self.arcline_path_3,
            "connectivity": self.connectivity,
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(content))


def _divider_segments(nodes: list[str], dashed: bool) -> list[dict]:
    """Divider segments along ``nodes``: dashed white between same-direction lanes, else none painted."""
    kind = "SINGLE_DASHED_WHITE" if dashed else "NIL"
    return [{"node_token": n, "segment_type": kind} for n in nodes]
