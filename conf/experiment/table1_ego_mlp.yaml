# @package _global_
# Reproduces: the AD-MLP baseline ("Is Ego Status All You Need?") beside Table 1 (LEAK: ego status is its only input; it ignores the scene and the path).
# Stage 2 (end to end) from the stage-1 checkpoint of experiment=perception (same seed):
#   ntt-train experiment=perception && ntt-train experiment=table1_ego_mlp
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: ego_mlp   # conf/model/planner/ego_mlp.yaml
  - override /stage: e2e               # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: table1_ego_mlp             # run dir: logs/train/table1_ego_mlp_seed<seed>
init_from: ${paths.log_dir}/train/perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights (null: from scratch)
stage:                          # training-stage keys (conf/stage)
  weights:                      # loss-group weights
    target: 0.0                   # this planner has no target module: L_target is not computed (ntt-train would also zero it)
