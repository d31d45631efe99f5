"""A nuScenes map expansion (v1.3), cropped around one scene -> MapData (global frame, meters).

The crop is the box around the scene's ego track grown by ``map_margin_m``; every record that
intersects it is read whole (the records of ``NuScenesMap.get_records_in_patch``, found through
an index of the map: :class:`RecordIndex`):

lanes
    ``lane`` and ``lane_connector`` (the junction lanes: ``lane_is_connector``) centerlines from
    their arcline paths (``discretize_lane`` every ``lane_resolution_m``). Width: twice the median
    distance from the centerline to its polygon's outline, clipped to [min, max]; a lane without a
    polygon gets the median of the others (``default_lane_width_m`` where none has one).
lane graph
    Successors from the map's connectivity (``get_outgoing_lane_ids``, restricted to the crop);
    left / right neighbours and road-segment ids from the geometry
    (:func:`ntt.scenario.lane_graph.infer_lane_graph`): nuScenes lists neither.
dividers
    ``road_divider`` lines (solid) and ``lane_divider`` lines (dashed).
boundaries, drivable
    The ``drivable_area`` polygons within the crop are the drivable polygons (their outlines; a
    hole, an island inside the drivable area, cannot be filled in MapData: its count is
    ``meta["drivable_holes"]``); the road boundaries are the outlines of their union, holes
    included, cut to the crop.
crossings
    ``ped_crossing`` polygons (open rings).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ntt.geometry import distinct_points, open_ring
from ntt.scenario.lane_graph import LaneGraphConfig, infer_lane_graph
from ntt.scenario.schema import MapData

LANE_LAYERS = ("lane", "lane_connector")
LINE_LAYERS = ("road_divider", "lane_divider")
LAYERS = (*LANE_LAYERS, *LINE_LAYERS, "ped_crossing", "drivable_area")


class RecordIndex:
    """The records of :data:`LAYERS` of one map in STR trees: the answer of the devkit's
    ``get_records_in_patch(box, LAYERS, mode="intersect")`` (same records, same order: a polygon
    record whose polygon intersects the box, a line record with a node strictly inside it), in a
    tree query per layer instead of a scan of the whole map per scene. Built once per map and
    process (:meth:`ntt.scenario.nuscenes.devkit.Root.index`)."""

    def __init__(self, nmap):
        import shapely
        from shapely.geometry import MultiPoint, MultiPolygon

        self.layers: dict[str, tuple[list[str], object, list[np.ndarray]]] = {}
        for layer in LAYERS:
            tokens, geoms, nodes = [], [], []
            for record in getattr(nmap, layer):
                if layer in LINE_LAYERS:
                    xy = np.array([[nmap.get("node", t)[c] for c in "xy"] for t in record["node_tokens"]])
                    if not len(xy):  # a few Queenstown lines have no node: never in a patch
                        continue
                    geom = MultiPoint(xy)
                    nodes.append(xy)
                elif layer == "drivable_area":
                    geom = MultiPolygon([nmap.extract_polygon(t) for t in record["polygon_tokens"]])
                else:
                    geom = nmap.extract_polygon(record["polygon_token"])
                tokens.append(record["token"])
                geoms.append(geom)
            self.layers[layer] = (tokens, shapely.STRtree(geoms), nodes)

    def query(self, box: tuple[float, float, float, float]) -> dict[str, list[str]]:
        """Per layer, the tokens of the records in the patch ``box`` (x_min, y_min, x_max, y_max)."""
        import shapely

        patch = shapely.box(*box)
        found = {}
        for layer, (tokens, tree, nodes) in self.layers.items():
            hits = sorted(int(i) for i in tree.query(patch, predicate="intersects"))
            if layer in LINE_LAYERS:  # the devkit's strict test on the nodes
                hits = [i for i in hits if _strictly_inside(nodes[i], box).any()]
            found[layer] = [tokens[i] for i in hits]
        return found


def _strictly_inside(xy: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    x0, y0, x1, y1 = box
    return (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)


@dataclass(frozen=True)
class NuScenesMapConfig:
    """Map reading options (meters)."""

    map_margin_m: float = 80.0  # the crop: the ego track's box grown by this
    lane_resolution_m: float = 0.5  # arcline paths are discretized at this spacing
    default_lane_width_m: float = 3.5  # when no lane of the crop has a polygon
    min_lane_width_m: float = 2.5  # polygon widths are clipped to [min, max]
    max_lane_width_m: float = 5.0


def crop_box(ego_xy: np.ndarray, margin: float) -> tuple[float, float, float, float]:
    """(x_min, y_min, x_max, y_max) of the ego track (T, 2) grown by ``margin`` m."""
    lo, hi = ego_xy.min(0) - margin, ego_xy.max(0) + margin
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def _ring(coords) -> np.ndarray:
    """An open ring (N, 2) of a shapely ring's coordinates (its closing point dropped)."""
    return open_ring(distinct_points(np.asarray(coords, dtype=np.float64)[:, :2]))


def _centerline(nmap, token: str, resolution: float) -> np.ndarray:
    from nuscenes.map_expansion.arcline_path_utils import discretize_lane

    poses = discretize_lane(nmap.arcline_path_3[token], resolution_meters=resolution)
    return distinct_points(np.asarray(poses, dtype=np.float64)[:, :2])


def _width(nmap, record: dict, lane: np.ndarray) -> float:
    """Twice the median distance (m) of the lane's interior points to its polygon outline; nan without one."""
    import shapely

    token = record.get("polygon_token")
    if not token:
        return float("nan")
    outline = nmap.extract_polygon(token).exterior
    pts = lane[1:-1] if len(lane) > 2 else lane.mean(0, keepdims=True)
    return 2.0 * float(np.median(shapely.distance(outline, shapely.points(pts))))


def _lines(geom) -> list[np.ndarray]:
    """Polylines (N, 2) of a shapely line / multi-line / collection (points dropped)."""
    if geom.is_empty:
        return []
    if geom.geom_type == "LineString":
        pts = distinct_points(np.asarray(geom.coords, dtype=np.float64)[:, :2])
        return [pts] if len(pts) >= 2 else []
    if hasattr(geom, "geoms"):
        return [line for g in geom.geoms for line in _lines(g)]
    return []


def read_map(
    nmap,
    index: RecordIndex,
    box: tuple[float, float, float, float],
    cfg: NuScenesMapConfig,
    lane_graph: LaneGraphConfig,
):
    """MapData of the records of ``nmap`` (a NuScenesMap, ``index`` its RecordIndex) intersecting
    ``box``, and its meta."""
    from shapely.geometry import LinearRing
    from shapely.geometry import box as shapely_box
    from shapely.ops import unary_union

    found = index.query(box)
    tokens, lanes, width, connector = [], [], [], []
    for layer in LANE_LAYERS:
        for token in found.get(layer, []):
            line = _centerline(nmap, token, cfg.lane_resolution_m)
            if len(line) < 2:
                continue
            tokens.append(token)
            lanes.append(line)
            width.append(_width(nmap, nmap.get(layer, token), line))
            connector.append(layer == "lane_connector")
    width = np.clip(np.array(width, dtype=np.float64), cfg.min_lane_width_m, cfg.max_lane_width_m)
    fill = float(np.nanmedian(width)) if np.isfinite(width).any() else cfg.default_lane_width_m
    width = np.where(np.isfinite(width), width, fill)
    index = {t: i for i, t in enumerate(tokens)}
    successors = [sorted(index[o] for o in nmap.get_outgoing_lane_ids(t) if o in index) for t in tokens]
    graph = infer_lane_graph(lanes, np.array(connector, dtype=bool), lane_graph)

    dividers, solid = [], []
    for layer, is_solid in (("road_divider", True), ("lane_divider", False)):
        for token in found.get(layer, []):
            for line in _lines(nmap.extract_line(nmap.get(layer, token)["line_token"])):
                dividers.append(line)
                solid.append(is_solid)
    crossings = [
        ring
        for token in found.get("ped_crossing", [])
        if len(
            ring := _ring(
                nmap.extract_polygon(nmap.get("ped_crossing", token)["polygon_token"]).exterior.coords
            )
        )
        >= 3
    ]
    polygons = [
        nmap.extract_polygon(p)
        for token in found.get("drivable_area", [])
        for p in nmap.get("drivable_area", token)["polygon_tokens"]
    ]
    polygons = [p for p in polygons if p.is_valid and not p.is_empty]
    drivable = [r for p in polygons if len(r := _ring(p.exterior.coords)) >= 3]
    holes = sum(len(p.interiors) for p in polygons)
    union = unary_union(polygons) if polygons else None
    boundaries: list[np.ndarray] = []
    if union is not None and not union.is_empty:
        crop = shapely_box(*box)
        parts = getattr(union, "geoms", [union])
        for part in parts:
            for ring in [part.exterior, *part.interiors]:
                boundaries += _lines(LinearRing(ring.coords).intersection(crop))
    mapdata = MapData(
        lanes=lanes,
        lane_width=width,
        lane_successors=successors,
        lane_left=graph.left,
        lane_right=graph.right,
        lane_road=graph.road,
        lane_is_connector=np.array(connector, dtype=bool),
        dividers=dividers,
        divider_solid=np.array(solid, dtype=bool),
        boundaries=boundaries,
        crossings=crossings,
        drivable=drivable,
    )
    return mapdata, {"lane_tokens": tokens, "drivable_holes": holes, "map_box": list(box)}
