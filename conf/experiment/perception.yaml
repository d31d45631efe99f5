# @package _global_
# Stage 1 of every paper row: perception and prediction only (w_m 1.0, w_a 0.25, planner off).
# Its last.ckpt is the init_from of the stage-2 experiments (table*_*.yaml).
#   ntt-train experiment=perception
defaults:                       # composition order (later entries override earlier ones)
  - override /stage: perception   # conf/stage/perception.yaml

name: perception                  # run dir: logs/train/perception_seed<seed>
suite:                          # validation metrics (conf/suite/val.yaml)
  perception: true              # map / detection AP and motion each epoch: the perception learning curve
