# @package _global_
# Reproduces: Table 3 row 'tgt+cmd' (the command instead of the path; LEAK: the command comes from the GT future; read val/turning/*).
# Stage 2 (end to end) from the stage-1 checkpoint of experiment=perception (same seed):
#   ntt-train experiment=perception && ntt-train experiment=table3_target_cmd
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: target_cmd   # conf/model/planner/target_cmd.yaml
  - override /stage: e2e           # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: table3_target_cmd                 # run dir: logs/train/table3_target_cmd_seed<seed>
init_from: ${paths.log_dir}/train/perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights (null: from scratch)
