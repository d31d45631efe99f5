"""Where the tests find the two real nuScenes scenes (ScenarioNet pickles): ``../shared/data`` beside
the repository, or the folder ``NTT_SHARED_DATA`` names (e.g. from a git worktree). Tests that need
them skip where they are absent. Import as ``from real_scenes import ...`` (tests/ is on sys.path)."""

from __future__ import annotations

import os
from pathlib import Path

from ntt.paths import REPO_ROOT

SHARED_DATA = Path(os.environ.get("NTT_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))
REAL_DIR = SHARED_DATA / "scenarionet_nuscenes_mini"
REAL_SCENES = ["scene-0061.pkl", "scene-0103.pkl"]
