# Target candidates, paper-like dense setting (DenseTNT: <= 1 m along the decoded centerlines,
# +-1 / +-2 m beside them; ~1000 on 6 decoded centerlines in scripts/benchmark_planner.py, ~4x the
# CPU default's cost in the target head). Select with model/planner/candidates=dense.
score_threshold: 0.5            # decoded centerlines with centerline probability >= this
centerline_class: 3             # map class index of centerlines
spacing: 1.0                    # max candidate spacing along a centerline (m, DenseTNT)
lateral_offsets: [-2.0, -1.0, 1.0, 2.0]  # sideways shifts around every centerline point (m, + = left; DenseTNT's +-2 m at 1 m)
max_subdivisions: 16            # cap on points per centerline segment (bounds memory on garbage maps)
forward_x: [2.0, 50.0]          # forward region grid, longitudinal extent (m; 3 s at ~17 m/s; DenseTNT: 2 .. 44)
forward_y: [-8.0, 8.0]          # forward region grid, lateral extent (m)
forward_spacing: 2.0            # forward region grid spacing (m)
x_range: [-10.0, 50.0]          # candidates outside this x range are dropped (m)
y_range: [-20.0, 20.0]          # candidates outside this y range are dropped (m)
dedup_resolution: 0.5           # near-duplicate candidates in one cell of this size are merged (m)
