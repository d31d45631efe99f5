# Constant-velocity reference planner (ntt.planning.constant_velocity_plan): no learnt parameters, ignores the scene.
# EGO STATUS-like input: it reads the ego's past motion (the last 0.5 s of ego_history). Evaluate it, do not train it:
#   ntt.evaluation.loading.load_module(<perception ckpt>, planner="const_vel")
_target_: ntt.model.planner.ConstVelPlanner  # the class
num_steps: 6                    # k plan waypoints
dt: 0.5                         # time between plan waypoints (s)
