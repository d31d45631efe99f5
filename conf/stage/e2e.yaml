# Stage 2, end to end (all modules): L = 1.0 L_map + 0.25 L_agent + 0.2 L_target + 1.0 L_plan.
# Start it from a stage-1 checkpoint with init_from=<perception run>/checkpoints/last.ckpt.
name: e2e                       # stage name (results table column)
weights:                        # loss-group weights; 0 = the group is not computed
  map: 1.0                      # w_m
  agent: 0.25                   # w_a
  target: 0.2                   # w_t
  plan: 1.0                     # w_p
run_planner: true               # run the planner in forward
monitor: val/all/l2_stp3_avg    # validation metric selecting the best checkpoint (ST-P3 / VAD average L2, all samples)
monitor_mode: min               # lower is better
