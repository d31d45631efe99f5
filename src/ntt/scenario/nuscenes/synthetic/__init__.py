"""A tiny nuScenes v1.0 data root written from procedural scenarios, in the schema that
nuscenes-devkit 1.2.0 reads (``NuScenes``, ``NuScenesMap``, ``NuScenesCanBus``), for the reader's
tests and benchmarks. Writing needs numpy, scipy, matplotlib and Pillow, not the devkit.

:func:`write_nuscenes_root` writes (scene name, Scenario) pairs as scenes of one location:

``<version>/*.json``                         the 13 tables
``maps/<md5>.png``                           the map table's semantic prior (a blank 10 x 10 mask)
``maps/expansion/<location>.json``           one map expansion (version 1.3) of all the scenes' maps
``samples/<CAM_*>/*.jpg``                    one tiny image per key frame and camera
``can_bus/<scene>_{pose,route,meta}.json``   for the scenes with CAN bus data

The LiDAR files are not written (their ``filename`` is set; nothing reads them).

Modules (imports go down the list)

``writer``          :func:`write_nuscenes_root`, :func:`procedural_scenarios`, :class:`SyntheticScene`
``scene``           one scene's records (log, samples, sample data, ego poses, annotations)
``map_expansion``   the map expansion file
``can_bus``         the CAN bus files
``tables``          the tables' records, tokens, chains and vocabulary
``sensors``         the LiDAR and camera rig (placement, rotation, intrinsics)
``poses``           times, fractional steps, the rear axle, CAN bus signals, quaternions

Place
    Each scene is translated by its own ``offset`` (global = procedural xy + offset), so that the
    scenes' maps lie side by side along x, ``MAP_MARGIN`` apart, with every coordinate positive.
    z = 0 is the ground.
Time
    Key frame (sample) k is scenario step 5k, at t_k = t_0 + 0.5 k + U(-0.01, 0.01) s (integer
    microseconds); step 5k + j is at t_k + j (t_{k+1} - t_k) / 5 (:func:`scene_steps` maps times
    back to steps, linearly beyond the first and last key frames). A scene keeps the steps
    0 .. 5 (K - 1) of its scenario, K = floor((T - 1) / 5) + 1.
Ego
    ``ego_pose`` is the rear axle (the devkit's vehicle frame: x forward, y left, z up), the
    procedural ego the box centre: rear axle = centre - R(yaw) [REAR_AXLE_TO_CENTRE, 0]. Between
    steps the centre is interpolated linearly and the heading on the unwrapped angle.
Sensors
    LIDAR_TOP at 20 Hz: the key frames and the 9 sweeps between two, a sweep belonging to the
    sample after it (as nuScenes: the devkit interpolates a sweep's boxes from that sample's
    ``prev``). The six cameras once per key frame, a few ms off the LiDAR. Every sample data has
    its own ego pose (same token, as nuScenes).
Annotations
    Per key frame, every agent valid at its step whose centre is within ``ANNOTATION_RADIUS`` of
    the ego's; an instance is a run of consecutive annotated key frames (an agent that leaves and
    comes back is a new instance). Size in the devkit's w, l, h order.
Map
    Lanes -> ``lane``, connectors -> ``lane_connector``: polygon the +-width/2 strip, centerline
    one straight arcline path per polyline segment, connectivity from the lane graph. Solid
    dividers -> ``road_divider``, dashed -> ``lane_divider``; crossings -> ``ped_crossing``; each
    drivable polygon -> a ``drivable_area``; each road id -> a ``road_segment`` (the convex hull
    of its lanes' strips). Road boundaries have no nuScenes layer (the drivable area's outline is
    the boundary there).
CAN bus
    ``pose`` at 50 Hz from the first to the last key frame (:func:`can_signals`), ``route`` the
    scenario's route polyline, ``meta`` the pose messages' count, rate and time span.
"""

from ntt.scenario.nuscenes.cameras import CAMERAS
from ntt.scenario.nuscenes.synthetic.poses import (
    REAR_AXLE_TO_CENTRE,
    can_signals,
    matrix_quaternion,
    rear_axle,
    scene_steps,
    yaw_quaternion,
)
from ntt.scenario.nuscenes.synthetic.sensors import LIDAR_TRANSLATION, camera_intrinsic, camera_rotation
from ntt.scenario.nuscenes.synthetic.writer import SyntheticScene, procedural_scenarios, write_nuscenes_root

__all__ = [
    "CAMERAS",
    "LIDAR_TRANSLATION",
    "REAR_AXLE_TO_CENTRE",
    "SyntheticScene",
    "camera_intrinsic",
    "camera_rotation",
    "can_signals",
    "matrix_quaternion",
    "procedural_scenarios",
    "rear_axle",
    "scene_steps",
    "write_nuscenes_root",
    "yaw_quaternion",
]
