# @package _global_
# Reproduces: Table 3 row 'tgt+emb' (a learnable embedding instead of the navigation feature; read val/turning/*).
# Stage 2 (end to end) from the stage-1 checkpoint of experiment=perception (same seed):
#   ntt-train experiment=perception && ntt-train experiment=table3_target_emb
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: target_emb   # conf/model/planner/target_emb.yaml
  - override /stage: e2e           # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: table3_target_emb                 # run dir: logs/train/table3_target_emb_seed<seed>
init_from: ${paths.log_dir}/train/perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights (null: from scratch)
