"""A slow, line-by-line numpy port of hustvl/VAD's planning collision (``plan_obj_box_col``).

Ported from VAD's public ``projects/mmdet3d_plugin/VAD/planner/metric_stp3.py``
(``PlanningMetric.get_birds_eye_view_label``, ``_get_poly_region_in_image``,
``evaluate_single_coll``, ``evaluate_coll``) and ``VAD.compute_planner_metric_stp3`` plus the
averaging in ``nuscenes_vad_dataset.py`` (the sum over samples with ``fut_valid_flag``, divided by
their number), one sample at a time, on VAD's own axes. Only the glue to VAD's inputs is ours:
ego-frame (x forward, y left) scenes become VAD's LiDAR frame (X = -y, Y = x, yaw + pi / 2),
and the agent poses per step are given directly (what VAD has after its cumsum of the stored
future offsets). numpy only, so it also runs in a venv with ``opencv-python-headless==4.7.0.72``
(which needs numpy < 2): ``fill_poly`` is real ``cv2.fillPoly`` there, else :func:`fill_poly_47`.

Also :func:`make_scenes` and :func:`random_quads`, the random inputs of the tests, and digests.
"""

from __future__ import annotations

import hashlib

import numpy as np

CATEGORY_INDEX = {"human": [2, 3, 4, 5, 6, 7, 8], "vehicle": [14, 15, 16, 17, 18, 19, 20, 21, 22, 23]}
# our agent class -> a nuScenes category index of VAD's table (vehicle.car, adult, bicycle, barrier)
CLASS_TO_NUSC = {0: 16, 1: 2, 2: 14, 3: 9}
X_BOUND = Y_BOUND = (-50.0, 50.0, 0.5)
EGO_W, EGO_L = 1.85, 4.084
T = 6


# ------------------------------------------------------------------ OpenCV 4.7 fillPoly, in numpy


def _tdiv(a: int, b: int) -> int:
    q = abs(a) // abs(b)
    return -q if (a < 0) != (b < 0) else q


def _clip_line(x1, y1, x2, y2, w, h):
    right, bottom = w - 1, h - 1

    def code(x, y):
        return (x < 0) + (x > right) * 2 + (y < 0) * 4 + (y > bottom) * 8

    c1, c2 = code(x1, y1), code(x2, y2)
    if (c1 & c2) == 0 and (c1 | c2) != 0:
        if c1 & 12:
            a = 0 if c1 < 8 else bottom
            x1 += _tdiv((a - y1) * (x2 - x1), y2 - y1)
            y1, c1 = a, (x1 < 0) + (x1 > right) * 2
        if c2 & 12:
            a = 0 if c2 < 8 else bottom
            x2 += _tdiv((a - y2) * (x2 - x1), y2 - y1)
            y2, c2 = a, (x2 < 0) + (x2 > right) * 2
        if (c1 & c2) == 0 and (c1 | c2) != 0:
            if c1:
                a = 0 if c1 == 1 else right
                y1 += _tdiv((a - x1) * (y2 - y1), x2 - x1)
                x1, c1 = a, 0
            if c2:
                a = 0 if c2 == 1 else right
                y2 += _tdiv((a - x2) * (y2 - y1), x2 - x1)
                x2, c2 = a, 0
    return (c1 | c2) == 0, x1, y1, x2, y2


def _line(img, x1, y1, x2, y2):
    """OpenCV's 8-connected Line: clipLine, left to right, Bresenham with err0 = D - 2d."""
    h, w = img.shape
    ok, x1, y1, x2, y2 = _clip_line(x1, y1, x2, y2, w, h)
    if not ok:
        return
    if x2 < x1:
        x1, y1, x2, y2 = x2, y2, x1, y1
    dx, dy = x2 - x1, y2 - y1
    sy = -1 if dy < 0 else 1
    dy = abs(dy)
    steep = dy > dx
    big, small = (dy, dx) if steep else (dx, dy)
    err, x, y = big - 2 * small, x1, y1
    for _ in range(big + 1):
        img[y, x] = 1
        minor = err < 0
        err += 2 * big - 2 * small if minor else -2 * small
        if steep:
            y, x = y + sy, x + minor
        else:
            x, y = x + 1, y + sy * minor


def fill_poly_47(img: np.ndarray, polys: list[np.ndarray], color: float) -> None:
    """``cv2.fillPoly(img, polys, color)`` of OpenCV 4.7 (LINE_8, shift 0) for one int polygon:
    its outline lines, then the scanline fill over half-open edge rows in 16.16 fixed point."""
    (pts,) = polys
    pts = [(int(x), int(y)) for x, y in pts]
    h, w = img.shape
    edges = []
    for i in range(len(pts)):
        (x0, y0), (x1, y1) = pts[i - 1], pts[i]
        _line(img, x0, y0, x1, y1)
        if y0 == y1:
            continue
        if y0 > y1:
            x0, y0, x1, y1 = x1, y1, x0, y0
        edges.append((y0, y1, x0 << 16, _tdiv((x1 - x0) << 16, y1 - y0)))
    for y in range(h):
        xs = sorted(x + (y - y0) * dx for y0, y1, x, dx in edges if y0 <= y < y1)
        for a, b in zip(xs[::2], xs[1::2], strict=True):
            lo, hi = max(-((-a) >> 16), 0), min(b >> 16, w - 1)
            if lo <= hi:
                img[y, lo : hi + 1] = color


def reference_fill_poly():
    """(fill_poly, name): real ``cv2.fillPoly`` when OpenCV 4.7 is importable, else the port."""
    try:
        import cv2
    except ImportError:
        return fill_poly_47, "numpy port of OpenCV 4.7"
    if not cv2.__version__.startswith("4.7."):
        return fill_poly_47, "numpy port of OpenCV 4.7"
    return cv2.fillPoly, f"cv2 {cv2.__version__}"


# ------------------------------------------------------------------ VAD's PlanningMetric, literally


class PlanningMetric:
    def __init__(self, fill_poly):
        self.fill_poly = fill_poly
        self.dx = np.array([X_BOUND[2], Y_BOUND[2]])
        self.bx = np.array([X_BOUND[0] + X_BOUND[2] / 2.0, Y_BOUND[0] + Y_BOUND[2] / 2.0])
        self.bev_resolution = self.dx
        self.bev_start_position = self.bx
        self.bev_dimension = np.array([round((b[1] - b[0]) / b[2]) for b in (X_BOUND, Y_BOUND)])
        self.W, self.H = EGO_W, EGO_L

    def get_birds_eye_view_label(self, poses, sizes, fut_mask, category):
        """poses (A, T, 3) LiDAR x, y, yaw per step; sizes (A, 2) length, width; category (A,)."""
        segmentation = np.zeros((T, *self.bev_dimension))
        pedestrian = np.zeros((T, *self.bev_dimension))
        for t in range(T):
            for i in range(poses.shape[0]):
                if fut_mask[i][t] == 1:
                    category_index = int(category[i])
                    agent_length, agent_width = sizes[i]
                    x_a, y_a, yaw_a = poses[i, t]
                    param = [x_a, y_a, yaw_a, agent_length, agent_width]
                    if category_index in CATEGORY_INDEX["vehicle"]:
                        self.fill_poly(segmentation[t], [self._get_poly_region_in_image(param)], 1.0)
                    if category_index in CATEGORY_INDEX["human"]:
                        self.fill_poly(pedestrian[t], [self._get_poly_region_in_image(param)], 1.0)
        return segmentation, pedestrian

    def _get_poly_region_in_image(self, param):
        lidar2cv_rot = np.array([[1, 0], [0, -1]])
        x_a, y_a, yaw_a, agent_length, agent_width = param
        trans_a = np.array([[x_a, y_a]]).T
        c, s = np.cos(yaw_a), np.sin(yaw_a)
        agent_corner = np.array(
            [
                [agent_length / 2, -agent_length / 2, -agent_length / 2, agent_length / 2],
                [agent_width / 2, agent_width / 2, -agent_width / 2, -agent_width / 2],
            ]
        )  # (2, 4)
        # np.matmul(rot_mat_a, agent_corner) + trans_a, written out (no BLAS fused multiply-add)
        agent_corner_lidar = (
            np.stack([c * agent_corner[0] + -s * agent_corner[1], s * agent_corner[0] + c * agent_corner[1]])
            + trans_a
        )
        # np.matmul(lidar2cv_rot, agent_corner_lidar): the diagonal rotation, written out
        rot = np.diag(lidar2cv_rot)[:, None]
        cv = agent_corner_lidar * rot
        agent_corner_cv2 = (
            cv - self.bev_start_position[:2, None] + self.bev_resolution[:2, None] / 2.0
        ).T / self.bev_resolution[:2]  # (4, 2)
        return np.round(agent_corner_cv2).astype(np.int32)

    def footprint(self):
        pts = np.array(
            [
                [-self.H / 2.0 + 0.5, self.W / 2.0],
                [self.H / 2.0 + 0.5, self.W / 2.0],
                [self.H / 2.0 + 0.5, -self.W / 2.0],
                [-self.H / 2.0 + 0.5, -self.W / 2.0],
            ]
        )
        pts = (pts - self.bx) / self.dx
        pts[:, [0, 1]] = pts[:, [1, 0]]
        return _polygon(pts[:, 1], pts[:, 0])

    def evaluate_single_coll(self, traj, segmentation):
        """traj (n_future, 2) in VAD's LiDAR frame; segmentation (T, 200, 200)."""
        rr, cc = self.footprint()
        rc = np.concatenate([rr[:, None], cc[:, None]], axis=-1)
        n_future, _ = traj.shape
        trajs_ = traj.reshape(n_future, 1, 2).copy()
        trajs_[:, :, [0, 1]] = trajs_[:, :, [1, 0]]
        trajs_ = trajs_ / self.dx + rc
        r = np.clip((self.bev_dimension[0] - trajs_[:, :, 0]).astype(np.int32), 0, self.bev_dimension[0] - 1)
        c = np.clip(trajs_[:, :, 1].astype(np.int32), 0, self.bev_dimension[1] - 1)
        collision = np.full(n_future, False)
        for t in range(n_future):
            collision[t] = np.any(segmentation[t, r[t], c[t]])
        return collision

    def evaluate_coll(self, trajs, gt_trajs, segmentation):
        """obj_box_coll_sum (n_future,) for one sample (VAD: B = 1)."""
        n_future = trajs.shape[1]
        obj_box_coll_sum = np.zeros(n_future)
        gt_box_coll = self.evaluate_single_coll(gt_trajs[0], segmentation)
        m2 = np.logical_not(gt_box_coll)
        box_coll = self.evaluate_single_coll(trajs[0], segmentation)
        obj_box_coll_sum[m2] += box_coll[m2]
        return obj_box_coll_sum


def _polygon(r, c):
    """skimage.draw.polygon for VAD's axis-aligned footprint: integer points inside or on it."""
    rr, cc = np.meshgrid(
        np.arange(np.ceil(r.min()), np.floor(r.max()) + 1),
        np.arange(np.ceil(c.min()), np.floor(c.max()) + 1),
        indexing="ij",
    )
    return rr.ravel().astype(np.int64), cc.ravel().astype(np.int64)


def vad_plan_obj_box_col(scene: dict, fill_poly) -> tuple[np.ndarray, np.ndarray]:
    """VAD's per-sample ``plan_obj_box_col_{1,2,3}s`` (S, 3) (0 where not ``fut_valid_flag``) and
    their mean over the valid samples (3,), both as fractions, of a scene dict of
    :func:`make_scenes` (ego frame)."""
    metric = PlanningMetric(fill_poly)
    per_sample = np.zeros((len(scene["plan"]), 3))
    for b in range(len(scene["plan"])):
        fut_valid_flag = bool(scene["gt_mask"][b].all())
        fut = scene["agent_future"][b].astype(np.float64)  # ego frame -> VAD's LiDAR frame
        poses = np.stack([-fut[..., 1], fut[..., 0], fut[..., 2] + np.pi / 2], -1)
        sizes = scene["agent_box"][b, :, 2:4].astype(np.float64)
        fut_mask = scene["agent_future_mask"][b] & scene["agent_mask"][b][:, None]
        category = [CLASS_TO_NUSC[int(k)] for k in scene["agent_class"][b]]
        segmentation, pedestrian = metric.get_birds_eye_view_label(poses, sizes, fut_mask, category)
        occupancy = np.logical_or(segmentation, pedestrian)
        to_lidar = lambda xy: np.stack([-xy[..., 1], xy[..., 0]], -1).astype(np.float64)  # noqa: E731
        pred, gt = to_lidar(scene["plan"][b])[None], to_lidar(scene["gt"][b][:, :2])[None]
        for i in range(3):
            if fut_valid_flag:
                cur_time = (i + 1) * 2
                obj_box_coll = metric.evaluate_coll(pred[:, :cur_time], gt[:, :cur_time], occupancy)
                per_sample[b, i] = obj_box_coll.mean()
    valid = scene["gt_mask"].all(axis=1)
    return per_sample, per_sample[valid].sum(axis=0) / valid.sum()


# ------------------------------------------------------------------ random scenes


def make_scenes(seed: int, n: int, agents: int = 8) -> dict[str, np.ndarray]:
    """``n`` random samples (ego frame, float32) for the VAD check: GT paths, plans around them (a
    stopped or jittering plan now and then, some far beyond the grid), agents near the ego at any
    yaw, partly outside the grid, invalid steps and padded agents, all classes; half the samples
    on a 0.25 m lattice with yaws in multiples of 45 degrees (values on cell and rounding
    boundaries), some with the GT itself colliding."""
    rng = np.random.default_rng(seed)
    lattice = np.arange(n) % 2 == 0
    speed = rng.uniform(0, 5, (n, 1, 1)) * rng.choice([0.0, 1.0], (n, 1, 1), p=[0.15, 0.85])
    turn = rng.normal(0, 0.15, (n, 1))
    heading = np.cumsum(np.repeat(turn, T, 1), axis=1)
    step = speed * np.stack([np.cos(heading), np.sin(heading)], -1)
    gt_xy = np.cumsum(step, axis=1)
    gt = np.concatenate([gt_xy, heading[..., None]], -1)
    plan = gt_xy + rng.normal(0, 1.0, (n, T, 2)) * rng.uniform(0, 1.5, (n, 1, 1))
    plan[::17] += np.array([48.0, 0.0])  # past the +50 m edge: clipped onto the border
    centre = rng.uniform(-12, 12, (n, agents, 1, 2)) * np.array([1.5, 1.0])
    centre[:, :2] = gt_xy[:, None, 2:3] + rng.uniform(-3, 3, (n, 2, 1, 2))  # near the GT: GT hits
    centre[::23, :, :, 0] += 45.0  # agents across the grid's far edge
    vel = rng.normal(0, 1.5, (n, agents, 1, 2))
    pos = centre + vel * np.arange(1, T + 1)[None, None, :, None]
    yaw = rng.uniform(-np.pi, np.pi, (n, agents, 1)) + rng.normal(0, 0.1, (n, agents, T)).cumsum(-1)
    size = np.stack([rng.uniform(0.3, 12, (n, agents)), rng.uniform(0.3, 3.5, (n, agents))], -1)
    q = lambda a, u: np.round(a / u) * u  # noqa: E731
    pos[lattice], size[lattice] = q(pos[lattice], 0.25), q(size[lattice], 0.25).clip(0.25)
    yaw[lattice] = q(yaw[lattice], np.pi / 4)
    plan[lattice], gt[lattice, :, :2] = q(plan[lattice], 0.25), q(gt[lattice, :, :2], 0.25)
    fut = np.concatenate([pos, yaw[..., None]], -1)
    box = np.concatenate([fut[:, :, 0, :2], size, fut[:, :, 0, 2:3]], -1)
    scenes = {
        "plan": plan,
        "gt": gt,
        "gt_mask": rng.random((n, T)) > 0.03,
        "agent_box": box,
        "agent_future": fut,
        "agent_future_mask": rng.random((n, agents, T)) > 0.15,
        "agent_mask": rng.random((n, agents)) > 0.1,
        "agent_class": rng.integers(0, 4, (n, agents)),
    }
    return {k: v.astype(np.float32) if v.dtype == np.float64 else v for k, v in scenes.items()}


def scene_digest(scene: dict[str, np.ndarray]) -> str:
    """sha256 of the scene arrays (the test checks it regenerates the very same scenes)."""
    h = hashlib.sha256()
    for k in sorted(scene):
        h.update(k.encode() + np.ascontiguousarray(scene[k]).tobytes())
    return h.hexdigest()


def random_quads(seed: int, n: int, rows: int, cols: int) -> np.ndarray:
    """(n, 4, 2) int32 rounded corners of rotated rectangles as VAD draws them: any yaw (a third
    in multiples of 45 degrees), thin to long, inside, across and outside the image edges."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-10, 10, (n, 2)) + rng.uniform(0, 1, (n, 2)) * [cols, rows]
    centre[::2] = np.round(centre[::2] * 2) / 2
    size = np.stack([rng.uniform(0.2, 40, n), rng.uniform(0.2, 10, n)], -1)
    size[::5] = size[::5] / 10  # tiny: rounding can fold them into lines, points, bow ties
    yaw = np.where(np.arange(n) % 3 == 0, rng.integers(0, 8, n) * np.pi / 4, rng.uniform(-np.pi, np.pi, n))
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    lx, ly = size[:, :1] / 2 * [1, -1, -1, 1], size[:, 1:] / 2 * [1, 1, -1, -1]
    pts = np.stack([centre[:, :1] + c * lx - s * ly, centre[:, 1:] + s * lx + c * ly], -1)
    return np.round(pts).astype(np.int32)


def mask_digest(mask: np.ndarray) -> np.ndarray:
    """(8,) uint8 digest of a binary image."""
    digest = hashlib.blake2b(np.packbits(mask.astype(bool)).tobytes(), digest_size=8).digest()
    return np.frombuffer(digest, dtype=np.uint8)
