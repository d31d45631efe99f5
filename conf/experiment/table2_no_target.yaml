# @package _global_
# Reproduces: Table 2 row 'without' target module (P attends to E_s, an MLP outputs the trajectory).
# Stage 2 (end to end) from the stage-1 checkpoint of experiment=perception (same seed):
#   ntt-train experiment=perception && ntt-train experiment=table2_no_target
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: no_target   # conf/model/planner/no_target.yaml
  - override /stage: e2e           # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: table2_no_target                 # run dir: logs/train/table2_no_target_seed<seed>
init_from: ${paths.log_dir}/train/perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights (null: from scratch)
stage:                          # training-stage keys (conf/stage)
  weights:                      # loss-group weights
    target: 0.0                   # this planner has no target module: L_target is not computed (ntt-train would also zero it)
