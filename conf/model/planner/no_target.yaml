# Table 2 'without' target module: P attends to E_s, an MLP outputs the plan directly.
_target_: ntt.model.planner.NoTargetPlanner  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_heads: 4                    # attention heads of every cross-attention
p_ego: path_start               # p_ego of P: path_start (ego relative to the path start) | origin (paper literal, zeros)
use_ego_status: false           # LEAK switch: add an MLP embedding of ego_status (speed, accel, yaw rate) to P
position_scale: 30.0            # meters dividing p_ego before g_e
num_steps: 6                    # k plan waypoints (0.5 s apart)
