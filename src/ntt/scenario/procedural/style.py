"""The knobs of the procedural world: how a town looks (:class:`TownStyle`) and how its traffic
and the ego expert behave (:class:`TrafficConfig`).

Units: meters, seconds, m/s, m/s^2. Every default here is documented next to the field so that
Hydra configs (``conf/data``) can override it by name.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TownStyle:
    """Geometry of a town: a perturbed grid of junctions joined by roads (global frame, x east,
    y north). ``default()`` is the training style, ``heldout()`` the test-only style."""

    name: str = "default"
    grid_nodes: tuple[int, int] = (4, 4)  # junctions along x, along y
    block_min: float = 80.0  # distance between neighbouring junction centres (m), uniform in [min, max]
    block_max: float = 115.0
    node_jitter: float = 5.0  # junction centres moved by up to this much in x and y (m)
    remove_edge_prob: float = 0.25  # chance to drop a road between two 4-way junctions (-> T junctions)
    lane_counts: tuple[int, ...] = (1, 2, 3)  # lanes per direction, drawn per road ...
    lane_count_probs: tuple[float, ...] = (0.35, 0.45, 0.2)  # ... with these probabilities
    lane_width_min: float = 2.8  # lane width (m), uniform per road
    lane_width_max: float = 4.6
    # speed limit of a road (m/s), uniform in [lo, hi] of its lanes per direction (1, 2, 3):
    # residential streets to arterials; a junction connector has the lower of its two roads'
    speed_limits: tuple[tuple[float, float], ...] = ((7.0, 10.0), (9.0, 13.0), (12.5, 16.5))
    curve_prob: float = 0.5  # chance that a road bends between its junctions
    min_curve_radius: float = 35.0  # tightest radius of a road's centre line (m) ...
    curve_design_accel: float = 1.5  # ... at least v^2 / this for its speed limit v (m/s^2)
    parking_prob: float = 0.4  # chance that a road has parking strips on both sides
    parking_width: float = 2.5  # parking strip beyond the outermost lane (m)
    gutter_width: float = 0.4  # curb offset beyond the outermost lane without parking (m)
    corner_radius: float = 5.0  # extra junction setback that rounds the curb corners (m)
    crossing_width: float = 3.0  # pedestrian crossings at every arm of 3- and 4-way junctions (m)
    sidewalk_offset: float = 1.5  # pedestrians walk this far beyond the curb (m)
    min_road_length: float = 20.0  # shortest road between two junction mouths (m)
    turn_prob: float = 0.75  # chance that the ego's destination is chosen to make it turn
    # share of the towns that drive on the left (ntt.scenario.mirror: the right-hand town reflected;
    # nuScenes: Singapore left, Boston right, about half each), drawn per seed apart from the town
    left_hand_share: float = 0.5

    @classmethod
    def default(cls) -> TownStyle:
        """The training / validation style."""
        return cls()

    @classmethod
    def heldout(cls) -> TownStyle:
        """The test-only style: other block sizes, more and wider lanes, curvier roads."""
        return cls(
            name="heldout",
            block_min=95.0,
            block_max=135.0,
            node_jitter=8.0,
            remove_edge_prob=0.35,
            lane_count_probs=(0.15, 0.45, 0.4),
            lane_width_min=3.0,
            lane_width_max=4.8,
            curve_prob=0.75,
            min_curve_radius=28.0,
            parking_prob=0.6,
            corner_radius=6.0,
        )


@dataclass(frozen=True)
class TrafficConfig:
    """Simulation of the traffic and the ego expert at ``dt`` for ``duration_s``.

    Car following is the Intelligent Driver Model (IDM): desired speed v0, time headway, minimum
    gap, maximum acceleration a, comfortable deceleration b.
    """

    duration_s: float = 20.0  # T = duration_s / dt + 1 steps
    dt: float = 0.1  # simulation step (s)
    num_vehicles: int = 30  # moving traffic vehicles
    num_parked: int = 30  # parked cars on parking strips (static: nearly free to simulate)
    num_pedestrians: int = 48
    num_works: int = 3  # roadworks near the ego's drive (ntt.scenario.procedural.street_objects): cones ...
    works_length_min: float = (
        6.0  # ... every cone_spacing along the curb over a length uniform in [min, max] (m)
    )
    works_length_max: float = 20.0
    cone_spacing: float = 2.0  # (m)
    num_bike_racks: int = 3  # racks of 1-4 parked bicycles on the sidewalks near the drive
    spawn_scale: float = 150.0  # town-wide spawns: weight exp(-distance to the ego start / scale) (m)
    # Near the ego's drive (its path from near_ego_behind behind the start to duration_s at its
    # desired speed ahead; "near": within near_ego_radius of it), see ntt.scenario.procedural.near_ego:
    near_ego_radius: float = 30.0  # (m) covers the BEV range's half width and the junction arms
    near_ego_behind: float = 20.0  # (m) the drive starts this far behind the ego
    near_ego_frac: float = 0.8  # share of the moving vehicles spawned on road lanes near the drive
    parked_near_frac: float = 0.8  # share of the parked cars on parking slots near the drive
    ped_near_frac: float = 0.8  # share of the pedestrians on sidewalks near the drive
    lead_prob: float = 0.6  # chance of a lead vehicle ahead of the ego in its lane at the start ...
    lead_gap_min: float = 8.0  # ... at a bumper gap uniform in [min, max] (m), widened where
    lead_gap_max: float = 30.0  # braking to its speed needs more, moved past a junction in the way
    truck_prob: float = 0.1  # vehicle sizes: truck 7.5 x 2.5, van 5.2 x 2.1, else car ~4.5 x 1.9
    van_prob: float = 0.15
    # desired speeds: a factor, uniform per vehicle, times the speed limit of the lane it is on
    vehicle_speed_factor_min: float = 0.75  # traffic
    vehicle_speed_factor_max: float = 1.1
    ego_speed_factor_min: float = 0.9  # the ego
    ego_speed_factor_max: float = 1.05
    accel: float = 1.8  # IDM a of traffic (m/s^2)
    ego_accel: float = 2.0  # IDM a of the ego (m/s^2)
    comfort_decel: float = 2.0  # IDM b (m/s^2)
    headway: float = 1.3  # IDM time headway (s)
    min_gap: float = 2.5  # IDM minimum bumper gap to a vehicle (m)
    stop_gap: float = 1.0  # IDM minimum gap to a stop line (m)
    max_decel: float = 6.0  # braking limit of traffic (m/s^2)
    ego_max_decel: float = 4.0  # braking limit of the ego (m/s^2)
    lat_accel: float = 1.5  # lateral acceleration that sets the speed in curves and turns (m/s^2)
    curve_decel: float = 1.5  # deceleration used to slow down before curves (m/s^2)
    lane_change_length: float = 40.0  # length of the ego's lane-change manoeuvre (m) ...
    lane_change_min_length: float = 25.0  # ... shortened down to this where the lane is short
    lane_change_cost: float = 10.0  # route planning: cost of a lane change (m)
    ego_priority: bool = True  # requests from the ego's route lanes rank first at junctions (green light)
    request_margin: float = 5.0  # junction reservation requested at headway + stopping distance + this (m)
    ped_speed_min: float = 1.0  # pedestrian walking speed (m/s), uniform
    ped_speed_max: float = 1.6
    ped_cross_prob: float = 0.1  # chance that a pedestrian walks over a crossing ...
    ped_cross_reach: float = 20.0  # ... starting at most this far from it along the road (m)
    ped_late_prob: float = 0.3  # chance that a pedestrian appears during the scenario
    max_resim: int = 3  # re-simulations without agents that touched the ego (see generate_scenario)
