# NTT: navigation path -> target point -> trajectory (NTT_METHOD.md sections 3-5).
defaults:                       # Hydra defaults list
  - candidates: dense           # target candidates: dense (default, paper-like, ~1000; chosen by the target search,
                                # docs/results.md) | cpu (~260; quickstart stage 2 237 s vs 323 s) (conf/model/planner/candidates)
  - _self_                      # this file after the preset
_target_: ntt.model.planner.NTTPlanner  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_heads: 4                    # attention heads of every cross-attention
path_features: true             # target head also reads each candidate's arc length along / distance from the nav path (false: the
                                # paper, positions only; quickstart, one seed: test target miss 48 -> 39 % with the deformable decoders)
signed_distance: true           # the path feature's distance carries its side (+ left of the path; false: unsigned): left-hand
                                # towns put the ego left of the path (quickstart test target miss: unsigned 41.7 %, signed 38.8 / 37.0 %, 2 seeds)
progress_prior: false           # LEAK (ego status): also each candidate's arc length minus the constant-speed progress v * 3 s
                                # (needs path_features and use_ego_status)
p_ego: path_start               # p_ego of P = maxpool(F^2) + g_e(p_ego): path_start (ego relative to the path start) | origin (paper literal, zeros)
num_blocks: 1                   # stacked target-head blocks ("stacked across stages")
teacher_forcing: false          # completion trained on the predicted target, as at eval (chosen by the target search,
                                # docs/results.md); true: on the GT-nearest candidate (DenseTNT)
target_offsets: false           # regress a per-candidate offset added to the chosen target (TNT; false: the paper,
                                # the target is a candidate)
use_ego_status: false           # LEAK switch: add an MLP embedding of ego_status (speed, accel, yaw rate) to P
position_scale: 30.0            # meters dividing positions fed to the perceptrons g_1, g_4, g_e
num_steps: 6                    # k plan waypoints (0.5 s apart)
