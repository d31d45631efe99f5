"""The 13 tables of a nuScenes version folder as records, their tokens and chains, and the
vocabulary tables (category, attribute, visibility)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ntt.scenario.nuscenes.devkit import TABLES
from ntt.vocabulary import CYCLIST, OBSTACLE, PEDESTRIAN, VEHICLE

CATEGORIES = {  # agent class -> nuScenes category
    VEHICLE: "vehicle.car",
    PEDESTRIAN: "human.pedestrian.adult",
    CYCLIST: "vehicle.bicycle",
    OBSTACLE: "movable_object.barrier",
}
CATEGORY_DESCRIPTIONS = {
    "vehicle.car": "Vehicle designed primarily for personal use.",
    "vehicle.truck": "Vehicles primarily designed to haul cargo.",
    "vehicle.bicycle": "Human or electric powered 2-wheeled vehicle designed to travel at lower speeds.",
    "human.pedestrian.adult": "Adult subcategory.",
    "movable_object.barrier": "Temporary road barrier placed in the scene in order to redirect traffic.",
    "movable_object.trafficcone": "All types of traffic cone.",
}
ATTRIBUTES = (
    "vehicle.moving",
    "vehicle.stopped",
    "vehicle.parked",
    "cycle.with_rider",
    "cycle.without_rider",
    "pedestrian.sitting_lying_down",
    "pedestrian.standing",
    "pedestrian.moving",
)
VISIBILITIES = (("1", "v0-40"), ("2", "v40-60"), ("3", "v60-80"), ("4", "v80-100"))
ANNOTATION_VISIBILITY = "4"


def make_token(*parts: object) -> str:
    """A nuScenes-like token (32 hex digits), a hash of ``parts``."""
    return hashlib.md5("/".join(str(p) for p in parts).encode()).hexdigest()


def link(records: list[dict]) -> list[dict]:
    """Set ``prev`` / ``next`` of a chain of records in order."""
    for i, r in enumerate(records):
        r["prev"] = records[i - 1]["token"] if i else ""
        r["next"] = records[i + 1]["token"] if i + 1 < len(records) else ""
    return records


class Tables:
    """The 13 tables' records."""

    def __init__(self) -> None:
        self.rows: dict[str, list[dict]] = {name: [] for name in TABLES}

    def add(self, table: str, token: str, **fields: object) -> str:
        self.rows[table].append({"token": token, **fields})
        return token

    def write(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        for name, rows in self.rows.items():
            (folder / f"{name}.json").write_text(json.dumps(rows))


def add_vocabulary(tables: Tables) -> dict[int, str]:
    """The category, attribute and visibility tables; agent class -> category token."""
    for name, description in CATEGORY_DESCRIPTIONS.items():
        tables.add("category", make_token("category", name), name=name, description=description)
    for name in ATTRIBUTES:
        tables.add("attribute", make_token("attribute", name), name=name, description=name)
    for token, level in VISIBILITIES:
        tables.add("visibility", token, level=level, description=f"visibility of whole object is {level}")
    return {cls: make_token("category", name) for cls, name in CATEGORIES.items()}
