"""Settings of the sample builder; Hydra configs under ``conf/`` set every field.

Distances in meters, angles in radians, probabilities in [0, 1]. The defaults follow the paper
where it speaks (BEV range, 20 points per map element, m = 10 navigation points at 5 m) and are
the project's documented choices elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ntt.frames import BEV_X_RANGE, BEV_Y_RANGE, RASTER_RES


@dataclass
class MapElementConfig:
    """Vectorized map elements (MapTR / VAD style, LaneGAP centerlines)."""

    num_points: int = 20  # points per element after resampling (paper: 20)
    dense_spacing: float = 1.0  # per-scenario resampling of every map polyline (m)
    min_length: float = 1.0  # clipped pieces shorter than this are dropped (m)
    max_centerlines: int = 40  # LaneGAP centerline elements kept per frame
    centerline_merge_m: float = 0.5  # a centerline wholly this close to a kept one is dropped; 0: off
    max_elements: int = 100  # all classes together (the model's map queries); extra are dropped


@dataclass
class NavConfig:
    """The navigation path: road-level, meter-level inaccurate, from the route only."""

    num_points: int = 10  # m: points after the start point (paper: 10, i.e. 50 m)
    spacing: float = 5.0  # resampling of the route (m, paper: 5)
    simplify_tolerance: float = 1.0  # Douglas-Peucker tolerance (m)
    road_centre: bool = True  # shift lane-level routes to the road centre where lane_road is known
    road_half_width: float = 12.0  # lanes farther than this from a route point are not its road (m)
    noise: bool = True  # master switch of the three errors below (False: the exact road path)
    lateral_std: float = 1.0  # per-drive lateral bias, normal (m)
    longitudinal_std: float = 2.0  # per-drive shift along the path, normal (m)
    jitter_std: float = 0.5  # smooth lateral jitter, stationary std (m)
    jitter_corr_length: float = 20.0  # jitter correlation exp(-d^2 / (2 l^2)) length l (m)
    search_ahead: float = 100.0  # per frame, the nearest point is searched this far past the last match (m)


@dataclass
class RasterConfig:
    """The sensor observation raster and its sensor effects (all off with ``noise = False``)."""

    res: float = RASTER_RES  # raster cell (m); the shape follows from the BEV range
    global_res: float = 0.25  # per-scenario static map grid (m)
    line_width: float = 0.5  # drawn width of dividers and boundaries (m, rounded to global cells)
    motion_compensated: bool = True  # True: history agent frames drawn in the t0 ego frame (ego motion
    # removed, hidden from the model); False: each in its own step's ego frame (static agents shift)
    noise: bool = True  # master switch of the sensor effects below
    occlusion: bool = True  # hide agent cells in the angular shadow of a nearer agent
    miss_prob: float = 0.05  # an agent is missed in a frame with this probability
    false_rate: float = 0.3  # mean number (Poisson) of false boxes per frame
    false_size_min: float = 0.5  # false box side, uniform in [min, max] (m)
    false_size_max: float = 2.0
    position_std: float = 0.15  # agent box centre noise per frame, normal per axis (m)
    worn_prob: float = 0.1  # a divider stretch is worn away (not drawn) with this probability
    worn_stretch: float = 3.0  # length of a worn stretch (m)


@dataclass
class CameraConfig:
    """The six surround cameras of the procedural world (:mod:`ntt.sample.cameras`; the rig:
    :mod:`ntt.camera_rig`): Sample keys ``cam_images``, ``cam_intrinsics``, ``cam_to_ego``."""

    enabled: bool = False  # render the cameras (False: the Sample has no camera keys)
    width: int = 176  # image width (pixels)
    height: int = 96  # image height (pixels)
    max_depth_m: float = 60.0  # ground farther than this along the optical axis is drawn as haze (m)
    noise: bool = True  # master switch of the photometric noise below
    brightness_std: float = 10.0  # per image, an offset of all pixels, normal (grey levels of 0..255)
    contrast_std: float = 0.1  # per image, the contrast factor about mid-grey 1 + normal(0, std)
    pixel_noise_std: float = 4.0  # per pixel and channel, normal (grey levels), quantized to integers

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1 or self.max_depth_m <= 0:
            raise ValueError(
                f"camera images need width, height >= 1 and max_depth_m > 0, got "
                f"{self.width} x {self.height}, {self.max_depth_m} m"
            )


@dataclass
class DecisionConfig:
    """Decision samples (:mod:`ntt.sample.decision`): which key frames are one, and the exits
    stored with them. The horizon is the sample's future, 3 s (``ntt.frames``)."""

    # reach: at max(ego speed at t0, speed_floor) for 3 s the ego would be at least entry_depth past
    # the junction entry (where the exits' lanes have begun to part); the floor lets a creeping ego
    # reach a junction right ahead
    speed_floor: float = 2.0  # m/s
    entry_depth: float = 5.0  # m
    # begun to turn: max |yaw(t) - yaw(t0)| over the history >= this (deg); road bends (radius >= 28 m
    # in the procedural styles) turn the ego by about 20 deg in 1.5 s
    max_history_turn_deg: float = 30.0
    route_offset_m: float = 5.0  # a junction whose entry is this far from the route polyline is not on it (m)
    approach_m: float = 20.0  # the road-level path through another exit starts this far before the junction
    exit_lane_m: float = 30.0  # an exit lane polyline: its connectors, then this far along the exit road (m)
    exit_lane_points: int = 20  # ... resampled to this many points, evenly along the arc


@dataclass
class SampleConfig:
    """Everything :func:`ntt.sample.builder.build_samples` needs."""

    x_range: tuple[float, float] = BEV_X_RANGE  # ego-frame BEV range, longitudinal (m)
    y_range: tuple[float, float] = BEV_Y_RANGE  # ego-frame BEV range, lateral (m)
    ego_duplicate_radius: float = 0.5  # a track this close to the ego centre is the ego itself (m)
    # EGO STATUS (LEAK) estimate: 0 (default, exact tracks such as the procedural world's): two-step
    # finite differences; > 0 (logged, noisy poses): the t0 derivatives of a least-squares quadratic fit
    # to the last status_window_s of the track (s). On the real scenes' 10 Hz poses the differences
    # put the acceleration's p5 / p95 at -9.6 / +9.2 m/s^2, a 1 s fit at -1.2 / +0.4
    status_window_s: float = 0.0
    # key frames: False (default): every t0 with 3 history key frames (1.5 s) and 6 future ones inside the
    # scenario; True (the VAD protocol, nuScenes' evaluated key frames): from the scenario's first step on, a
    # history frame before its start padded with that first step (ego pose, agent raster frame) and marked
    # False in ego_history_mask: 3 more samples per scenario, its number of key frames - 6 in all
    pad_history: bool = False
    map: MapElementConfig = field(default_factory=MapElementConfig)
    nav: NavConfig = field(default_factory=NavConfig)
    raster: RasterConfig = field(default_factory=RasterConfig)
    decision: DecisionConfig = field(default_factory=DecisionConfig)
    cameras: CameraConfig = field(default_factory=CameraConfig)

    def __post_init__(self) -> None:
        if self.status_window_s < 0:
            raise ValueError(f"status_window_s must be >= 0 s, got {self.status_window_s}")
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name} must be (low, high) with low < high, got {(lo, hi)}")
