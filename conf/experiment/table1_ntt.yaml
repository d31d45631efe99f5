# @package _global_
# Reproduces: Table 1 row NTT, Table 2 row 'with (NTT)' and, on the turning subset (val/turning/*), Table 3 row 'tgt+path (NTT)'.
# Stage 2 (end to end) from the stage-1 checkpoint of experiment=perception (same seed):
#   ntt-train experiment=perception && ntt-train experiment=table1_ntt
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: ntt   # conf/model/planner/ntt.yaml
  - override /stage: e2e           # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: table1_ntt                 # run dir: logs/train/table1_ntt_seed<seed>
init_from: ${paths.log_dir}/train/perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights (null: from scratch)
