# Target candidates, CPU default (ntt.model.planner.candidates.CandidateConfig defaults). DenseTNT's idea at a coarser step:
# points along the decoded centerlines, beside them, and a forward region. Paper-like dense
# setting (~1000): model/planner/candidates=dense.
score_threshold: 0.5            # decoded centerlines with centerline probability >= this
centerline_class: 3             # map class index of centerlines
spacing: 2.0                    # max candidate spacing along a centerline (m; DenseTNT: 1.0)
lateral_offsets: [-1.5, 1.5]    # sideways shifts around every centerline point (m, + = left; DenseTNT: +-1, +-2)
max_subdivisions: 16            # cap on points per centerline segment (bounds memory on garbage maps)
forward_x: [2.0, 50.0]          # forward region grid, longitudinal extent (m; 3 s at ~17 m/s, real driving's top speed)
forward_y: [-8.0, 8.0]          # forward region grid, lateral extent (m)
forward_spacing: 2.0            # forward region grid spacing (m): an end point anywhere in it is < 1.5 m from a candidate
                                # (on the quickstart test split with no lane decoded, the nearest candidate is > 2 m
                                # from the GT end point in 0 % of samples, against 25 % with the former 4 m grid from 4 m)
x_range: [-10.0, 50.0]          # candidates outside this x range are dropped (m)
y_range: [-20.0, 20.0]          # candidates outside this y range are dropped (m)
dedup_resolution: 1.5           # near-duplicate candidates in one cell of this size are merged (m; the lateral
                                # offset: ~30 % fewer candidates than 1.0 m, nearest-to-GT 0.63 vs 0.58 m)
