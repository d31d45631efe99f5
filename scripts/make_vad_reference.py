"""Record VAD's collision metric with the real OpenCV 4.7 (tests/data/vad_cv47_reference.npz).

VAD's environment pins ``opencv-python==4.7.0.72`` (its requirements.txt), whose ``fillPoly``
differs from OpenCV >= 4.8; 4.7 wheels need numpy < 2, so they cannot live in the project's venv.
This script runs in a throw-away venv with numpy and that OpenCV only:

    python3.11 -m venv /tmp/cv47 && /tmp/cv47/bin/pip install "numpy<2" opencv-python-headless==4.7.0.72
    /tmp/cv47/bin/python scripts/make_vad_reference.py

It stores, for the test scenes (tests/vad_reference.py ``make_scenes``) and for random integer
quads, what VAD's code (the line-by-line port in tests/vad_reference.py) gives with the real
``cv2.fillPoly``; tests/test_metrics_collision_grid.py checks the torch implementation against it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import vad_reference as ref  # noqa: E402

OUT = ROOT / "tests" / "data" / "vad_cv47_reference.npz"
SCENE_SEED, SCENE_COUNT = 0, 400
QUAD_SEED, QUAD_COUNT, QUAD_IMAGE = 1, 2000, (32, 48)  # image rows, columns (not square)


def main() -> None:
    import cv2

    if not cv2.__version__.startswith("4.7."):
        sys.exit(f"needs OpenCV 4.7 (VAD's opencv-python==4.7.0.72), found {cv2.__version__}")
    scene = ref.make_scenes(SCENE_SEED, SCENE_COUNT)
    per_sample, mean = ref.vad_plan_obj_box_col(scene, cv2.fillPoly)
    quads = ref.random_quads(QUAD_SEED, QUAD_COUNT, *QUAD_IMAGE)
    masks = []
    for q in quads:
        img = np.zeros(QUAD_IMAGE)
        cv2.fillPoly(img, [q], 1.0)
        masks.append(ref.mask_digest(img))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        OUT,
        opencv_version=np.array(cv2.__version__),
        scene_seed=SCENE_SEED,
        scene_count=SCENE_COUNT,
        scene_sha256=np.array(ref.scene_digest(scene)),
        per_sample=per_sample,
        mean=mean,
        quads=quads,
        quad_image=np.array(QUAD_IMAGE),
        quad_mask_digest=np.stack(masks),
    )
    print(f"{OUT}: OpenCV {cv2.__version__}, {SCENE_COUNT} samples, VAD col (%) {100 * mean}")


if __name__ == "__main__":
    main()
