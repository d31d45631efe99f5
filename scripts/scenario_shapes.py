"""Scenario-level statistics the samples do not hold, for the real scenes and procedural drives
(docs/benchmarks.md, "Procedural world vs real scenes"; ``ntt-stats`` gives the per-sample ones).

    .venv/bin/python scripts/scenario_shapes.py --seeds 16
    .venv/bin/python scripts/scenario_shapes.py --seeds 16 --real-dir ../shared/data/scenarionet_nuscenes_mini

Per source: the junction connectors within ``--near`` m of the ego's drive (count, share of
straight ones, below 30 deg of heading change, and the p10 / p50 / p90 heading change of the
turning ones, deg) and, from :func:`ntt.scenario.procedural.density.scenario_density`, the share
of key frames with a lead vehicle within 30 m in the ego's lane, the ego's travel (m) and its
share of stopped steps. Real: every ``*.pkl`` of ``--real-dir``; procedural: seeds 0..N-1 of
the default (training) and held-out (test) styles.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ntt.scenario.procedural import TownStyle, generate_scenario
from ntt.scenario.procedural.density import scenario_density
from ntt.scenario.scenarionet import read_scenarionet
from ntt.scenario.schema import Scenario

STRAIGHT_DEG = 30.0


def connector_turns(scn: Scenario, near: float) -> np.ndarray:
    """(C,) heading change (deg) of the connector lanes within ``near`` m of the ego's track."""
    tree, out = cKDTree(scn.ego.xy), []
    for i in np.flatnonzero(scn.map.lane_is_connector):
        p = scn.map.lanes[i]
        if len(p) < 3 or tree.query(p)[0].min() > near:
            continue
        h = np.unwrap(np.arctan2(np.diff(p[:, 1]), np.diff(p[:, 0])))
        out.append(np.degrees(abs(h[-1] - h[0])))
    return np.array(out)


def summary(name: str, scenarios: list[Scenario], near: float) -> str:
    turns = np.concatenate([connector_turns(s, near) for s in scenarios])
    dens = [scenario_density(s) for s in scenarios]
    bent = turns[turns >= STRAIGHT_DEG]
    pct = np.percentile(bent, [10, 50, 90]) if len(bent) else np.full(3, np.nan)
    lead = np.mean(np.concatenate([d.lead for d in dens]))
    travel, stopped = np.mean([d.travel for d in dens]), np.mean([d.stopped for d in dens])
    return (
        f"{name}: {len(scenarios)} scenarios; connectors near the drive {len(turns)}, straight "
        f"{np.mean(turns < STRAIGHT_DEG):.2f}, turn angle p10 / p50 / p90 {pct[0]:.0f} / {pct[1]:.0f} / "
        f"{pct[2]:.0f} deg; lead vehicle {lead:.3f} of key frames; travel {travel:.1f} m; "
        f"stopped {stopped:.3f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=16, help="procedural seeds 0..N-1 per style")
    ap.add_argument("--near", type=float, default=40.0, help="connectors within this of the ego's track (m)")
    ap.add_argument("--real-dir", type=Path, default=Path("../shared/data/scenarionet_nuscenes_mini"))
    args = ap.parse_args()
    real = [read_scenarionet(p) for p in sorted(args.real_dir.glob("*.pkl"))]
    if real:
        print(summary("real", real, args.near))
    for style in (TownStyle.default(), TownStyle.heldout()):
        scenarios = [generate_scenario(seed, style) for seed in range(args.seeds)]
        print(summary(f"procedural {style.name}", scenarios, args.near))


if __name__ == "__main__":
    main()
