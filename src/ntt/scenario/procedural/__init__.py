"""The procedural driving world, the embedded default data source.

``generate_scenario(seed, style, traffic)`` draws a town (:mod:`.town`), the ego's route and
path (:mod:`.expert`), traffic and parked cars (:mod:`.traffic`), pedestrians
(:mod:`.pedestrians`) and static street objects (:mod:`.street_objects`: cones, barriers,
parked bicycles), most of them near the ego's drive (:mod:`.near_ego`), and simulates
``traffic.duration_s`` at 10 Hz (:mod:`.simulate`). Global frame: x east, y north, meters,
radians. Deterministic: the only randomness is ``np.random.default_rng(seed)``, and a second
stream of the same seed that decides the traffic side: a share ``style.left_hand_share`` of the
scenarios is reflected into left-hand traffic (:func:`ntt.scenario.mirror.mirror_scenario`) after
the simulation, so a seed's town and drive are the same on either side.

Validity guarantee: the simulation is built so that the ego never touches another agent (IDM
gaps, junction reservations, yielding at crossings, gap acceptance for lane changes). As a last
resort, any agent whose box still overlaps the ego box at some step is removed and the scenario
is simulated again (at most ``traffic.max_resim`` times, then such agents are dropped without
re-simulating); ``meta["resims"]`` counts the re-simulations.
"""

from __future__ import annotations

import numpy as np

from ntt.scenario.mirror import TRAFFIC_SIDES, mirror_scenario
from ntt.scenario.procedural.boxes import box_corners, boxes_overlap
from ntt.scenario.procedural.expert import EgoPlan, plan_ego
from ntt.scenario.procedural.near_ego import ego_drive, start_xy
from ntt.scenario.procedural.paths import lane_values, make_paths, speed_envelope, stack_entries
from ntt.scenario.procedural.pedestrians import Pedestrians, spawn_pedestrians
from ntt.scenario.procedural.simulate import SimInput, SimResult, simulate
from ntt.scenario.procedural.street_objects import StreetObjects, place_street_objects
from ntt.scenario.procedural.style import TownStyle, TrafficConfig
from ntt.scenario.procedural.town import Town, build_town
from ntt.scenario.procedural.traffic import Parked, Vehicles, place_parked, spawn_vehicles
from ntt.scenario.schema import EgoTrack, Route, Scenario, Tracks
from ntt.vocabulary import EGO_LENGTH, EGO_WIDTH, PEDESTRIAN, VEHICLE

__all__ = ["TownStyle", "TrafficConfig", "generate_scenario", "build_town", "Town"]


def _priority(town: Town, ego: EgoPlan, cfg: TrafficConfig) -> frozenset[int]:
    """Connectors leaving the ego's route lanes (their requests rank first), if ``ego_priority``."""
    if not cfg.ego_priority:
        return frozenset()
    succ, conn = town.map.lane_successors, town.map.lane_is_connector
    return frozenset(c for lane in ego.lanes for c in succ[lane] if conn[c])


def _sim_input(town: Town, ego: EgoPlan, veh: Vehicles, peds: Pedestrians, cfg: TrafficConfig) -> SimInput:
    paths = make_paths([ego.polyline] + veh.polylines)
    entries = stack_entries([ego.entries] + veh.entries)
    factor = np.concatenate([[ego.speed_factor], veh.speed_factor])
    v_des = factor[:, None] * lane_values(paths, entries, town.speed_limit)
    v_env = speed_envelope(paths, v_des, cfg.lat_accel, cfg.curve_decel)
    s0 = np.concatenate([[ego.s0], veh.s0])
    v0 = np.minimum(np.concatenate([[ego.v0], veh.v0]), paths.lookup(v_env, s0))
    n = len(s0)
    accel = np.full(n, cfg.accel)
    accel[0] = cfg.ego_accel
    max_decel = np.full(n, cfg.max_decel)
    max_decel[0] = cfg.ego_max_decel
    return SimInput(
        paths=paths,
        entries=entries,
        s0=s0,
        v0=v0,
        v_env=v_env,
        length=np.concatenate([[EGO_LENGTH], veh.length]),
        accel=accel,
        max_decel=max_decel,
        enabled=np.ones(n, bool),
        lc_start=ego.lc_start,
        lc_lane=ego.lc_lane,
        lc_off=ego.lc_off,
        ped_paths=make_paths(peds.polylines) if peds.polylines else None,
        ped_speed=peds.speed,
        ped_spawn=peds.spawn,
        ped_crossing=peds.crossing,
        ped_gate=peds.gate,
        ped_gate_end=peds.gate_end,
        ped_enabled=np.ones(len(peds.speed), bool),
        priority=_priority(town, ego, cfg),
    )


def _tracks(
    x: SimInput,
    res: SimResult,
    veh: Vehicles,
    parked: Parked,
    peds: Pedestrians,
    objects: StreetObjects,
    dt: float,
) -> tuple[EgoTrack, Tracks]:
    """The ego and the agents: vehicles, parked cars, pedestrians, then the street objects."""
    xy, yaw = x.paths.sample(res.s)  # (T, V, 2), (T, V)
    heading = np.stack([np.cos(yaw), np.sin(yaw)], -1)
    vel = res.v[..., None] * heading
    ego = EgoTrack(xy[:, 0].copy(), yaw[:, 0].copy(), vel[:, 0].copy(), EGO_LENGTH, EGO_WIDTH)
    steps = res.s.shape[0]
    parts_xy, parts_yaw, parts_vel, parts_valid = [xy[:, 1:]], [yaw[:, 1:]], [vel[:, 1:]], [res.alive[:, 1:]]
    n_park = len(parked.length)
    parts_xy.append(np.broadcast_to(parked.pose[None, :, :2], (steps, n_park, 2)))
    parts_yaw.append(np.broadcast_to(parked.pose[None, :, 2], (steps, n_park)))
    parts_vel.append(np.zeros((steps, n_park, 2)))
    parts_valid.append(np.ones((steps, n_park), bool))
    n_ped = len(peds.speed)
    if n_ped:
        pxy, pyaw = x.ped_paths.sample(res.ped_s)
        speed = np.diff(res.ped_s, axis=0, append=res.ped_s[-1:]) / dt
        parts_xy.append(pxy)
        parts_yaw.append(pyaw)
        parts_vel.append(speed[..., None] * np.stack([np.cos(pyaw), np.sin(pyaw)], -1))
        parts_valid.append(res.ped_valid)
    n_obj = len(objects.length)
    parts_xy.append(np.broadcast_to(objects.pose[None, :, :2], (steps, n_obj, 2)))
    parts_yaw.append(np.broadcast_to(objects.pose[None, :, 2], (steps, n_obj)))
    parts_vel.append(np.zeros((steps, n_obj, 2)))
    parts_valid.append(np.ones((steps, n_obj), bool))
    agents = Tracks(
        xy=np.concatenate(parts_xy, 1).transpose(1, 0, 2).copy(),
        yaw=np.concatenate(parts_yaw, 1).T.copy(),
        vel=np.concatenate(parts_vel, 1).transpose(1, 0, 2).copy(),
        length=np.concatenate([veh.length, parked.length, peds.size, objects.length]),
        width=np.concatenate([veh.width, parked.width, peds.size, objects.width]),
        cls=np.concatenate(
            [np.full(len(veh.length) + n_park, VEHICLE), np.full(n_ped, PEDESTRIAN), objects.cls]
        ).astype(np.int64),
        valid=np.concatenate(parts_valid, 1).T.copy(),
        ids=[f"vehicle_{i}" for i in range(len(veh.length))]
        + [f"parked_{i}" for i in range(n_park)]
        + [f"pedestrian_{i}" for i in range(n_ped)]
        + [f"street_object_{i}" for i in range(n_obj)],
    )
    return ego, agents


def ego_collisions(ego: EgoTrack, agents: Tracks) -> np.ndarray:
    """(A,) bool: agents whose box overlaps the ego box at some valid step."""
    reach = (np.hypot(ego.length, ego.width) + np.hypot(agents.length, agents.width)) / 2
    close = agents.valid & (np.linalg.norm(agents.xy - ego.xy[None], axis=-1) < reach[:, None])
    a, t = np.nonzero(close)
    hit = np.zeros(agents.num_agents, bool)
    if len(a):
        ca = box_corners(agents.xy[a, t], agents.yaw[a, t], agents.length[a], agents.width[a])
        ce = box_corners(ego.xy[t], ego.yaw[t], np.full(len(t), ego.length), np.full(len(t), ego.width))
        hit[a[boxes_overlap(ca, ce)]] = True
    return hit


def _keep(tracks: Tracks, keep: np.ndarray) -> Tracks:
    return Tracks(
        tracks.xy[keep],
        tracks.yaw[keep],
        tracks.vel[keep],
        tracks.length[keep],
        tracks.width[keep],
        tracks.cls[keep],
        tracks.valid[keep],
        [i for i, k in zip(tracks.ids, keep, strict=True) if k],
    )


def generate_scenario(
    seed: int, style: TownStyle | None = None, traffic: TrafficConfig | None = None
) -> Scenario:
    """One procedural scenario (source "procedural", dt = traffic.dt, T = duration_s / dt + 1)."""
    style = style or TownStyle.default()
    cfg = traffic or TrafficConfig()
    if cfg.duration_s <= 0 or cfg.dt <= 0:
        raise ValueError(f"duration_s and dt must be > 0, got {cfg.duration_s}, {cfg.dt}")
    rng = np.random.default_rng(seed)
    town = build_town(rng, style)
    plan = plan_ego(rng, town, style, cfg)
    drive = ego_drive(plan, cfg)
    veh = spawn_vehicles(rng, town, style, cfg, plan, drive)
    parked = place_parked(rng, town, cfg, plan, drive)
    peds = spawn_pedestrians(rng, town, style, cfg, start_xy(plan), drive)
    objects = place_street_objects(rng, town, style, cfg, drive)
    x = _sim_input(town, plan, veh, peds, cfg)
    steps = int(round(cfg.duration_s / cfg.dt)) + 1
    n_veh, n_park, n_ped = len(veh.length), len(parked.length), len(peds.speed)
    keep = np.ones(n_veh + n_park + n_ped + len(objects.length), bool)
    resims = 0
    while True:
        res = simulate(town, x, cfg, steps, stop_back=style.crossing_width + 1.0)
        ego, agents = _tracks(x, res, veh, parked, peds, objects, cfg.dt)
        hit = ego_collisions(ego, agents) & keep
        if not hit.any() or resims == cfg.max_resim:
            break
        keep &= ~hit
        x.enabled[1:] = keep[:n_veh]
        x.ped_enabled = keep[n_veh + n_park : n_veh + n_park + n_ped]
        resims += 1
    agents = _keep(agents, keep & ~hit)
    scenario = Scenario(
        scenario_id=f"procedural-{style.name}-{seed}",
        source="procedural",
        dt=cfg.dt,
        map=town.map,
        agents=agents,
        ego=ego,
        route=Route(lanes=list(plan.lanes), polyline=plan.polyline),
        meta={
            "style": style.name,
            "seed": int(seed),
            "resims": resims,
            "lane_changes": len(plan.lc_start),
            "traffic_side": TRAFFIC_SIDES[0],
        },
    )
    return mirror_scenario(scenario) if left_hand(seed, style) else scenario


def left_hand(seed: int, style: TownStyle) -> bool:
    """Whether scenario ``seed`` drives on the left: a draw of its own stream (seed, 1), so that the
    share changes no other draw of the scenario."""
    if not 0.0 <= style.left_hand_share <= 1.0:
        raise ValueError(f"left_hand_share must be in [0, 1], got {style.left_hand_share}")
    return bool(np.random.default_rng([seed, 1]).random() < style.left_hand_share)
