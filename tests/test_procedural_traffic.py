"""Traffic around the ego: the density measure (hand-worked), the near-drive test against a
brute force, safe gaps (hand-worked), vehicles on the ego's lanes start at a safe gap, crossers
start within reach of their crossing, and the near-ego spawning really fills the BEV range."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ntt.scenario.procedural import TownStyle, TrafficConfig, build_town, generate_scenario
from ntt.scenario.procedural.density import key_steps, scenario_density
from ntt.scenario.procedural.expert import plan_ego
from ntt.scenario.procedural.near_ego import ego_drive, safe_gap, start_xy
from ntt.scenario.procedural.pedestrians import GATE_CLEARANCE, spawn_pedestrians
from ntt.scenario.procedural.traffic import EGO_HALF_LENGTH, spawn_vehicles
from ntt.scenario.schema import EgoTrack, MapData, Route, Scenario, Tracks
from ntt.vocabulary import PEDESTRIAN, VEHICLE

CFG = TrafficConfig()
STYLES = [TownStyle.default(), TownStyle.heldout()]


def _straight_scenario(offsets: list[tuple[float, float, float, int]], valid_until: list[int]) -> Scenario:
    """The ego drives +x at 10 m/s for 20 s on a straight route; agent k keeps the offset
    (dx, dy, yaw, class) from the ego, valid at steps < valid_until[k]."""
    t = np.arange(201)
    ego_xy = np.stack([t * 1.0, np.zeros(201)], 1)
    ego = EgoTrack(ego_xy, np.zeros(201), np.tile([10.0, 0.0], (201, 1)))
    off = np.array([o[:2] for o in offsets])
    agents = Tracks(
        xy=ego_xy[None] + off[:, None],
        yaw=np.tile(np.array([o[2] for o in offsets])[:, None], (1, 201)),
        vel=np.zeros((len(offsets), 201, 2)),
        length=np.full(len(offsets), 4.5),
        width=np.full(len(offsets), 1.9),
        cls=np.array([o[3] for o in offsets]),
        valid=t[None] < np.array(valid_until)[:, None],
    )
    empty = MapData(
        [], np.zeros(0), [], np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool), [], [], [], [], []
    )
    route = Route([], np.array([[-50.0, 0.0], [400.0, 0.0]]))
    return Scenario("straight", "test", 0.1, empty, agents, ego, route)


def test_density_hand_worked():
    steps = key_steps(201)
    assert steps[0] == 15 and steps[-1] == 170 and len(steps) == 32
    agents = [
        (20.0, 0.0, 0.0, VEHICLE),  # 0: in range, lead
        (20.0, 5.0, 0.0, VEHICLE),  # 1: in range, the next lane
        (20.0, 0.5, np.pi / 2, VEHICLE),  # 2: in range, crossing
        (10.0, 0.0, 0.0, PEDESTRIAN),  # 3: in range, not a vehicle
        (40.0, 0.0, 0.0, VEHICLE),  # 4: too far ahead (and > 30 m: no lead)
        (-10.0, 0.0, 0.0, VEHICLE),  # 5: in range, behind
        (25.0, -14.0, 0.0, VEHICLE),  # 6: in range at the corner
    ]
    d = scenario_density(_straight_scenario(agents, [201] * 7))
    assert (d.in_range == 6).all() and d.lead.all()
    assert d.travel == pytest.approx(200.0) and d.stopped == 0.0
    # only the lead vehicle, valid until step 100: counted and leading at key frames before it
    d = scenario_density(_straight_scenario(agents[:1] + agents[1:3], [100, 201, 201]))
    assert (d.in_range == np.where(steps < 100, 3, 2)).all()
    assert (d.lead == (steps < 100)).all()


def test_safe_gap_hand_worked():
    cfg = TrafficConfig(min_gap=2.5, headway=1.3, comfort_decel=2.0)
    # a slower vehicle ahead: the ego needs 2.5 + 10 * 1.3 + (100 - 36) / 4 = 31.5 m
    assert safe_gap(True, 10.0, 6.0, cfg) == pytest.approx(31.5)
    # a faster one ahead: only min gap and headway, 2.5 + 7.8
    assert safe_gap(True, 6.0, 10.0, cfg) == pytest.approx(10.3)
    # a faster one behind the ego is the follower: 2.5 + 13 + 16
    assert safe_gap(False, 6.0, 10.0, cfg) == pytest.approx(31.5)


def _plans():
    """(rng, town, style, ego plan, drive) for 5 seeds of each style, rng as generate_scenario
    leaves it before the traffic is spawned."""
    out = []
    for style in STYLES:
        for seed in range(5):
            rng = np.random.default_rng(seed)
            town = build_town(rng, style)
            plan = plan_ego(rng, town, style, CFG)
            out.append((rng, town, style, plan, ego_drive(plan, CFG)))
    return out


def test_drive_near_matches_brute_force():
    for _, town, _, plan, drive in _plans()[::3]:
        pts = np.concatenate(town.map.lanes[:40])
        dist = np.linalg.norm(pts[:, None] - drive.points[None], axis=-1).min(1)
        assert np.array_equal(drive.near(pts), dist <= CFG.near_ego_radius)
        gaps = np.linalg.norm(np.diff(drive.points, axis=0), axis=1)
        assert gaps.max() <= 5.0 + 1e-6 and np.linalg.norm(drive.points[0] - start_xy(plan)) <= 20.0 + 1e-6


def test_vehicles_on_the_ego_lanes_start_at_a_safe_gap():
    checked = 0
    for rng, town, style, plan, drive in _plans():
        veh = spawn_vehicles(rng, town, style, CFG, plan, drive)
        ego_off = {}
        for lane, off, _, _ in plan.entries:
            ego_off.setdefault(lane, off)
        for entries, s0, v0, length in zip(veh.entries, veh.s0, veh.v0, veh.length, strict=True):
            lane = entries[0][0]
            if lane in ego_off:
                p = ego_off[lane] + s0
                gap = abs(p - plan.s0) - EGO_HALF_LENGTH - length / 2
                assert gap >= safe_gap(p > plan.s0, plan.v0, v0, CFG) - 1e-9
                checked += 1
        # every vehicle starts on a road lane inside its spawn range
        for entries, s0 in zip(veh.entries, veh.s0, strict=True):
            lane = entries[0][0]
            assert not town.map.lane_is_connector[lane]
            assert 2.0 <= s0 <= town.lane_length[lane] - style.crossing_width - 8.0 + 1e-9
    assert checked >= 8  # the lead vehicles and others really are on the ego's lanes


def test_crossers_start_within_reach_of_their_crossing():
    crossers, n = 0, 0
    for rng, town, style, plan, drive in _plans():
        n += 1
        peds = spawn_pedestrians(rng, town, style, CFG, start_xy(plan), drive)
        assert len(peds.speed) == CFG.num_pedestrians
        cross = peds.crossing >= 0
        # gate = walked to the crossing + sidewalk offset - clearance, walked <= reach
        walked = peds.gate[cross] - style.sidewalk_offset + GATE_CLEARANCE
        # (walked along the sidewalk, a little longer than along the reference line where it bends)
        assert (walked <= 1.2 * CFG.ped_cross_reach).all() and (walked >= 2.0).all()
        crossers += int(cross.sum())
    assert crossers >= 0.5 * CFG.ped_cross_prob * CFG.num_pedestrians * n


def test_agents_near_the_ego_fill_the_bev_range():
    """Minimum density (the brief's goal: mean >= 8 agents in the BEV range per sample), lead
    vehicles in a share of the samples, and the knobs matter: without near-ego spawning the
    same counts give far fewer agents around the ego. The ego still drives. 12 drives per style:
    a drive has its lead vehicle within 30 m at most key frames or at none."""
    town_wide = dataclasses.replace(
        CFG, near_ego_frac=0.0, parked_near_frac=0.0, ped_near_frac=0.0, lead_prob=0.0
    )
    for style in STYLES:
        near = [scenario_density(generate_scenario(seed, style, CFG)) for seed in range(12)]
        far = [scenario_density(generate_scenario(seed, style, town_wide)) for seed in range(12)]
        counts = np.concatenate([d.in_range for d in near])
        assert counts.mean() >= 8.0 and np.percentile(counts, 95) >= 13.0, style.name
        assert np.concatenate([d.lead for d in near]).mean() >= 0.1, style.name  # town-wide: ~0.02
        assert counts.mean() >= 1.8 * np.concatenate([d.in_range for d in far]).mean(), style.name
        assert np.mean([d.travel for d in near]) >= 80.0 and np.mean([d.stopped for d in near]) <= 0.3
