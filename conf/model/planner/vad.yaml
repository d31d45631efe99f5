# VAD's planner: ego query -> agents -> map, 3 command modes, the command selects one.
# LEAK: the command is computed from the ground-truth future (at test time too).
_target_: ntt.model.planner.VADPlanner  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_heads: 4                    # attention heads of every cross-attention
use_ego_status: false           # LEAK switch: add an MLP embedding of ego_status (speed, accel, yaw rate) to the ego query
num_steps: 6                    # k plan waypoints (0.5 s apart)
