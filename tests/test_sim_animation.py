"""The drive animation (ntt.sim.animation): frames, where the ego, agents and plans are drawn, the
collision status and bad settings, on a hand-made straight road.

The road runs along +x (y in [-5, 5]); the ego drives in the right lane (y = -2.5) at 1 m per step
(10 m/s), ``ego_xy[t] = (t, -2.5)``, heading east. Agents: a parked vehicle at (15, 2.5), a 1 x 1 m
obstacle in the ego's lane at (20, -2.5) (the boxes overlap while |t - 20| <= 2.042 + 0.5, steps
18 .. 22) and a pedestrian present for the first 10 steps.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ntt.scenario.schema import MapData, Route, Tracks
from ntt.sim.animation import (
    PLAN_COLOUR,
    AnimationConfig,
    DriveFrames,
    PlanAt,
    animate_drive,
    plans_from_ego_frame,
)
from ntt.sim.metrics.drive import Drive
from ntt.viz.draw import AGENT_COLOURS, EGO_COLOUR
from ntt.vocabulary import OBSTACLE, PEDESTRIAN, VEHICLE

T = 30
TOL = 16  # per-channel tolerance of a GIF pixel (256-colour palettes) to a drawn colour


def road_map() -> MapData:
    lanes = [np.array([[-50.0, -2.5], [100.0, -2.5]]), np.array([[100.0, 2.5], [-50.0, 2.5]])]
    return MapData(
        lanes=lanes,
        lane_width=np.array([5.0, 5.0]),
        lane_successors=[[], []],
        lane_left=np.array([-1, -1]),
        lane_right=np.array([-1, -1]),
        lane_road=np.array([0, 0]),
        lane_is_connector=np.array([False, False]),
        dividers=[np.array([[-50.0, 0.0], [100.0, 0.0]])],
        divider_solid=np.array([False]),
        boundaries=[np.array([[-50.0, -5.0], [100.0, -5.0]]), np.array([[-50.0, 5.0], [100.0, 5.0]])],
        crossings=[np.array([[40.0, -5.0], [44.0, -5.0], [44.0, 5.0], [40.0, 5.0]])],
        drivable=[np.array([[-50.0, -5.0], [100.0, -5.0], [100.0, 5.0], [-50.0, 5.0]])],
    )


def make_drive() -> Drive:
    steps = np.arange(T, dtype=np.float64)
    ego = np.stack([steps, np.full(T, -2.5)], 1)
    xy = np.zeros((3, T, 2))
    xy[0], xy[1], xy[2] = (15.0, 2.5), (20.0, -2.5), (5.0, 7.0)
    valid = np.ones((3, T), bool)
    valid[2, 10:] = False
    agents = Tracks(
        xy=xy,
        yaw=np.zeros((3, T)),
        vel=np.zeros((3, T, 2)),
        length=np.array([4.5, 1.0, 0.6]),
        width=np.array([1.9, 1.0, 0.6]),
        cls=np.array([VEHICLE, OBSTACLE, PEDESTRIAN]),
        valid=valid,
        ids=["parked_0", "object_0", "pedestrian_0"],
    )
    route = Route(lanes=[0], polyline=np.array([[-50.0, -2.5], [100.0, -2.5]]))
    return Drive(ego, np.zeros(T), np.full(T, 10.0), agents, road_map(), route, ego.copy(), np.zeros(T))


def rgb(colour: str) -> np.ndarray:
    return np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])


def gif_frames(path) -> list[np.ndarray]:
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB")).astype(int))
    return out


def pixel(frames: DriveFrames, height: int, dx_m: float, dy_m: float) -> tuple[int, int]:
    """(row, column) of the point (dx_m, dy_m) m from the view's centre: the axes box's centre,
    axes width / view_m pixels per meter, north (+y) up."""
    x0, y0, x1, y1 = frames.ax.bbox.extents
    per_m = (x1 - x0) / frames.cfg.view_m
    return int(height - ((y0 + y1) / 2 + dy_m * per_m)), int((x0 + x1) / 2 + dx_m * per_m)


def is_colour(image: np.ndarray, rc: tuple[int, int], colour: str) -> bool:
    """Is a pixel within 1 of ``rc`` (anti-aliasing, pixel snapping) ``colour``?"""
    r, c = rc
    window = image[r - 1 : r + 2, c - 1 : c + 2]
    return bool((np.abs(window - rgb(colour)).max(-1) <= TOL).any())


def test_one_frame_per_drawn_step_at_fps(tmp_path):
    drive = make_drive()
    path = animate_drive(drive, tmp_path / "a" / "drive.gif", title="route 0")
    im = Image.open(path)
    assert path == tmp_path / "a" / "drive.gif"
    assert im.format == "GIF"
    assert im.n_frames == 15  # steps 0, 2, .., 28
    path = animate_drive(drive, tmp_path / "b.gif", cfg=AnimationConfig(fps=5, every=7))
    im = Image.open(path)
    assert im.n_frames == 5  # steps 0, 7, 14, 21, 28
    assert im.info["duration"] == 200  # ms per frame at 5 fps


def test_ego_and_agents_drawn_where_they_are(tmp_path):
    drive, cfg = make_drive(), AnimationConfig(every=10)
    path = animate_drive(drive, tmp_path / "d.gif", cfg=cfg)
    images = gif_frames(path)  # steps 0, 10, 20
    frames = DriveFrames(drive, cfg=cfg)
    h = images[0].shape[0]
    for image in images:  # the view follows the ego: its box is at the centre, along +x (east)
        assert is_colour(image, pixel(frames, h, 0.0, 0.0), EGO_COLOUR)
        assert is_colour(image, pixel(frames, h, 1.5, 0.0), EGO_COLOUR)  # inside the 4.084 m length
        assert not is_colour(image, pixel(frames, h, 0.0, 1.5), EGO_COLOUR)  # outside the 1.85 m width
    # the parked vehicle at (15, 2.5): 15 m east and 5 m north of the ego at step 0, 5 m east at 10
    assert is_colour(images[0], pixel(frames, h, 15.0, 5.0), AGENT_COLOURS[VEHICLE])
    assert is_colour(images[1], pixel(frames, h, 5.0, 5.0), AGENT_COLOURS[VEHICLE])
    assert not is_colour(images[1], pixel(frames, h, 15.0, 5.0), AGENT_COLOURS[VEHICLE])
    # the pedestrian at (5, 7) is drawn while valid (step 0) and gone at step 10
    assert is_colour(images[0], pixel(frames, h, 5.0, 9.5), AGENT_COLOURS[PEDESTRIAN])
    assert not is_colour(images[1], pixel(frames, h, -5.0, 9.5), AGENT_COLOURS[PEDESTRIAN])


def test_latest_plan_and_its_target_are_drawn(tmp_path):
    drive, cfg = make_drive(), AnimationConfig(every=4)
    first = PlanAt(0, [[4.0, -2.5], [8.0, -2.5]], candidates=[[10.0, 0.0], [12.0, 0.0]], target=[12.0, -2.5])
    second = PlanAt(10, [[14.0, -2.5]], target=[16.0, 2.5])  # no candidates
    images = gif_frames(animate_drive(drive, tmp_path / "p.gif", plans=[second, first], cfg=cfg))
    frames = DriveFrames(drive, cfg=cfg)
    h, plan_colour, gold = images[0].shape[0], PLAN_COLOUR, "#ffd700"
    # step 8 (frame 2), ego at x = 8: the first plan's target 4 m ahead, its waypoint at x = 4 behind
    assert is_colour(images[2], pixel(frames, h, 4.0, 0.0), gold)
    assert is_colour(images[2], pixel(frames, h, -4.0, 0.0), plan_colour)
    # step 12 (frame 3), ego at x = 12: the second plan (made at 10) replaced it
    assert is_colour(images[3], pixel(frames, h, 4.0, 5.0), gold)
    assert not is_colour(images[3], pixel(frames, h, 0.0, 0.0), gold)
    assert is_colour(images[3], pixel(frames, h, 2.0, 0.0), plan_colour)
    # without plans neither is drawn
    bare = gif_frames(animate_drive(drive, tmp_path / "n.gif", cfg=cfg))
    assert len(bare) == len(images) == 8
    assert not is_colour(bare[2], pixel(frames, h, 4.0, 0.0), gold)
    assert not is_colour(bare[2], pixel(frames, h, -4.0, 0.0), plan_colour)


def test_status_line_time_speed_and_collision():
    frames = DriveFrames(make_drive())
    for step, hit in ((10, False), (17, False), (18, True), (22, True), (23, False)):
        frames.draw(step)
        text = frames.status.get_text()
        assert f"t = {step / 10:4.1f} s" in text and "10.0 m/s" in text and "0.0 m from log" in text
        assert ("collision (obstacle)" in text) == hit, (step, text)


def test_plans_from_ego_frame():
    drive = make_drive()
    drive.ego_yaw[5] = np.pi / 2  # facing north at step 5, at (5, -2.5)
    plans = plans_from_ego_frame(drive, np.array([[[1.0, 0.0]], [[10.0, 1.0]]]), replan_steps=5)
    assert [p.step for p in plans] == [0, 5]
    np.testing.assert_allclose(plans[0].xy, [[1.0, -2.5]])
    np.testing.assert_allclose(plans[1].xy, [[5.0 - 1.0, -2.5 + 10.0]], atol=1e-12)  # 10 ahead, 1 left
    with pytest.raises(ValueError, match="past the drive"):
        plans_from_ego_frame(drive, np.zeros((7, 6, 2)), replan_steps=5)  # step 30 of 30 steps


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"every": 0}, "every"), ({"fps": 0}, "fps"), ({"view_m": -1.0}, "view_m"), ({"every": 1.5}, "every")],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"AnimationConfig.{field} "):
        AnimationConfig(**kwargs)


def test_bad_path_and_plan_step(tmp_path):
    drive = make_drive()
    with pytest.raises(ValueError, match=r"\.gif"):
        animate_drive(drive, tmp_path / "drive.png")
    with pytest.raises(ValueError, match="PlanAt.step"):
        animate_drive(drive, tmp_path / "drive.gif", plans=[PlanAt(T, [[0.0, 0.0]])])
    with pytest.raises(ValueError, match="PlanAt.target"):
        PlanAt(0, [[0.0, 0.0]], target=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="PlanAt.xy"):
        PlanAt(0, [[0.0, 0.0, 0.0]])  # waypoints with a heading
