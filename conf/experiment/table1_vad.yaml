# @package _global_
# Reproduces: Table 1 row VAD-Base (our VAD-style planner, command-selected; LEAK: the command comes from the GT future) and Table 3 row VAD (turning subset, val/turning/*).
# Stage 2 (end to end) from the stage-1 checkpoint of experiment=perception (same seed):
#   ntt-train experiment=perception && ntt-train experiment=table1_vad
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: vad   # conf/model/planner/vad.yaml
  - override /stage: e2e           # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: table1_vad                 # run dir: logs/train/table1_vad_seed<seed>
init_from: ${paths.log_dir}/train/perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights (null: from scratch)
stage:                          # training-stage keys (conf/stage)
  weights:                      # loss-group weights
    target: 0.0                   # this planner has no target module: L_target is not computed (ntt-train would also zero it)
