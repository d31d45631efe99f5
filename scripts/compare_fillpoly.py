"""How OpenCV versions' ``cv2.fillPoly`` differ on the boxes VAD's collision metric draws.

30,000 random rotated boxes (length 1-24 cells, width 1-6 cells, any yaw) on a 200 x 200 grid
(VAD's 0.5 m cells over +-50 m), corners rounded half to even as VAD's
``_get_poly_region_in_image``. Each OpenCV version runs in a venv of its own (4.7 wheels need
numpy < 2), so the script writes one version's masks, then compares two files:

    python3.11 -m venv /tmp/cv47 && /tmp/cv47/bin/pip install "numpy<2" opencv-python-headless==4.7.0.72
    python3.11 -m venv /tmp/cv48 && /tmp/cv48/bin/pip install "numpy<2" opencv-python-headless==4.8.0.74
    /tmp/cv47/bin/python scripts/compare_fillpoly.py write /tmp/b47.npy
    /tmp/cv48/bin/python scripts/compare_fillpoly.py write /tmp/b48.npy
    /tmp/cv48/bin/python scripts/compare_fillpoly.py compare /tmp/b47.npy /tmp/b48.npy
"""

from __future__ import annotations

import sys

import numpy as np

COUNT, SIZE = 30_000, 200


def boxes(seed: int = 0) -> np.ndarray:
    """(COUNT, 4, 2) int32 rounded corners (x, y) of random rotated boxes on the grid."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0, SIZE, (COUNT, 2))
    half_l, half_w = rng.uniform(1, 24, COUNT)[:, None] / 2, rng.uniform(1, 6, COUNT)[:, None] / 2
    yaw = rng.uniform(-np.pi, np.pi, COUNT)[:, None]
    lx, ly = np.array([1, -1, -1, 1]) * half_l, np.array([1, 1, -1, -1]) * half_w
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.stack([centre[:, :1] + c * lx - s * ly, centre[:, 1:] + s * lx + c * ly], -1)
    return np.round(corners).astype(np.int32)


def write(path: str) -> None:
    import cv2

    masks = np.zeros((COUNT, SIZE, SIZE), np.uint8)
    for mask, quad in zip(masks, boxes(), strict=True):
        cv2.fillPoly(mask, [quad], 1)
    np.save(path, masks)
    print(f"OpenCV {cv2.__version__}: {COUNT} masks in {path}")


def compare(path_a: str, path_b: str) -> None:
    a, b = np.load(path_a, mmap_mode="r"), np.load(path_b, mmap_mode="r")
    differ = np.array([(a[i] != b[i]).any() for i in range(COUNT)])
    extra = np.array([(b[i] > a[i]).any() for i in range(COUNT)])
    print(
        f"{differ.sum()} of {COUNT} boxes filled differently ({100 * differ.mean():.1f} %); "
        f"{(differ & extra).sum()} of them with pixels set only by the second version"
    )


if __name__ == "__main__":
    if sys.argv[1:2] == ["write"] and len(sys.argv) == 3:
        write(sys.argv[2])
    elif sys.argv[1:2] == ["compare"] and len(sys.argv) == 4:
        compare(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
