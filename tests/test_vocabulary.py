"""The shared vocabulary: its values are the stored data's and the trained models' (pinned here),
it sits at the ground floor, and the layers above take these names from it, not from each other."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
from fake_batch import fake_batch

from ntt import vocabulary
from ntt.sample.labels import command_from_future
from ntt.viz.figures import sample_title
from ntt.vocabulary import AGENT_CLASSES, COMMANDS, LEFT, MAP_CLASSES, RIGHT, STRAIGHT, command_name

SRC = Path(vocabulary.__file__).parent
INTERNALS = ("ntt.sample", "ntt.scenario.schema", "ntt.data.stats")  # where these names lived before


def ntt_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {
        n.module
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("ntt")
    }


def test_values_are_the_stored_encodings():
    # Sample.command, Sample.map_class, Sample.agent_class of every data set and checkpoint written so far
    assert (RIGHT, LEFT, STRAIGHT) == (0, 1, 2) and COMMANDS == ("right", "left", "straight")
    assert MAP_CLASSES == ("divider", "boundary", "crossing", "centerline")
    assert AGENT_CLASSES == ("vehicle", "pedestrian", "cyclist", "obstacle")
    future = np.zeros((6, 3))
    future[-1, 1] = -3.0  # 3 m to the right (y left) at 3 s
    assert COMMANDS[command_from_future(future)] == "right"
    assert command_name(LEFT) == "left" and command_name(7) == "?"


def test_vocabulary_is_the_ground_floor():
    assert ntt_imports(SRC / "vocabulary.py") == set()


def test_metrics_and_model_take_the_vocabulary_not_the_data_internals():
    for layer in ("metrics", "model", "losses", "viz"):
        for path in (SRC / layer).rglob("*.py"):
            bad = {m for m in ntt_imports(path) if m.startswith(INTERNALS)}
            assert not bad, f"{path.relative_to(SRC)} imports {bad}"


# the data layers from the bottom up: each imports only the ground floor and the layers below it
DATA_LAYERS = ("ntt.scenario", "ntt.sample", "ntt.data")
GROUND = ("ntt.vocabulary", "ntt.frames", "ntt.geometry", "ntt.camera_rig", "ntt.paths")


def test_data_layers_import_only_downwards():
    for i, layer in enumerate(DATA_LAYERS):
        allowed = (*GROUND, *DATA_LAYERS[: i + 1])
        for path in (SRC / layer.split(".")[1]).rglob("*.py"):
            bad = {m for m in ntt_imports(path) if m not in ("ntt",) and not m.startswith(allowed)}
            assert not bad, f"{path.relative_to(SRC)} ({layer}) imports {bad}"


def test_the_simulator_imports_nothing_above_it():
    # sim sits beside lit and evaluation: it drives what they load, never the other way round
    above = ("ntt.cli", "ntt.lit", "ntt.evaluation")
    for path in (SRC / "sim").rglob("*.py"):
        bad = {m for m in ntt_imports(path) if m.startswith(above)}
        assert not bad, f"{path.relative_to(SRC)} imports {bad}"
    for path in SRC.rglob("*.py"):
        if not path.is_relative_to(SRC / "sim") and path.parent != SRC / "cli":
            assert not {m for m in ntt_imports(path) if m.startswith("ntt.sim")}, path


def test_titles_name_the_command_from_the_vocabulary():
    batch = fake_batch(B=1)
    batch["command"][0] = LEFT
    outputs = {"plan": batch["ego_future"][..., :2].clone()}
    assert "[LEAK] left" in sample_title(batch, outputs, 0)
