# Stage 1, perception and prediction: L = 1.0 L_map + 0.25 L_agent; the planner is not run
# (so it gets no gradient and is not updated).
name: perception                # stage name (results table column)
weights:                        # loss-group weights; 0 = the group is not computed
  map: 1.0                      # w_m
  agent: 0.25                   # w_a
  target: 0.0                   # w_t
  plan: 0.0                     # w_p
run_planner: false              # run the planner in forward (needed when w_t or w_p > 0)
monitor: val/loss               # validation metric selecting the best checkpoint
monitor_mode: min               # lower is better
