# Table 3 'tgt+cmd': the target planner with an embedding of the 3-way command instead of P.
# LEAK: the command is computed from the ground-truth future (at test time too).
_target_: ntt.model.planner.TargetCmdPlanner  # the class
dim: 64                         # token width D; must equal the encoder / decoders width
num_heads: 4                    # attention heads of every cross-attention
num_blocks: 1                   # stacked target-head blocks ("stacked across stages")
teacher_forcing: true           # train completion on the GT-nearest candidate (DenseTNT); eval uses the predicted target
use_ego_status: false           # LEAK switch: add an MLP embedding of ego_status (speed, accel, yaw rate) to P
position_scale: 30.0            # meters dividing positions fed to the perceptrons g_1, g_4, g_e
num_steps: 6                    # k plan waypoints (0.5 s apart)
candidates:                     # where target candidates go (ntt.model.planner.candidates.CandidateConfig)
  score_threshold: 0.5          # decoded centerlines with centerline probability >= this
  centerline_class: 3           # map class index of centerlines
  spacing: 1.0                  # max candidate spacing along a centerline (m, DenseTNT)
  lateral_offsets: [-2.0, -1.0, 1.0, 2.0]  # sideways shifts around every centerline point (m, + = left)
  max_subdivisions: 16          # cap on points per centerline segment (bounds memory on garbage maps)
  forward_x: [2.0, 44.0]        # forward region grid, longitudinal extent (m; 3 s at ~15 m/s)
  forward_y: [-8.0, 8.0]        # forward region grid, lateral extent (m)
  forward_spacing: 2.0          # forward region grid spacing (m)
  x_range: [-10.0, 50.0]        # candidates outside this x range are dropped (m)
  y_range: [-20.0, 20.0]        # candidates outside this y range are dropped (m)
  dedup_resolution: 0.5         # near-duplicate candidates in one cell of this size are merged (m)
