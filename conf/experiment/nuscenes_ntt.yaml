# @package _global_
# Stage 2 (end to end, the NTT planner) on nuScenes v1.0-trainval from the stage-1 checkpoint of
# experiment=nuscenes_perception (same seed); tested on val (5,119 samples with 6 future key frames):
#   ntt-train experiment=nuscenes_ntt test=true
defaults:                       # composition order (later entries override earlier ones)
  - nuscenes_perception           # the data keys (conf/experiment/nuscenes_perception.yaml)
  - override /model/planner: ntt  # conf/model/planner/ntt.yaml
  - override /stage: e2e          # w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0

name: nuscenes_ntt                # run dir: logs/train/nuscenes_ntt_seed<seed>
init_from: ${paths.log_dir}/train/nuscenes_perception_seed${seed}/checkpoints/last.ckpt  # stage-1 weights
suite:                          # validation metrics (conf/suite/val.yaml)
  perception: false             # the planner's learning curve; stage 1 logged perception AP
