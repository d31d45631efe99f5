# Navigation-following reference planner: the shape of nav_path from the ego's projection on it, at the past speed.
# No learnt parameters, ignores the scene. EGO STATUS-like input: the speed comes from the last 0.5 s of ego_history.
# Evaluate it, do not train it: ntt.evaluation.loading.load_module(<perception ckpt>, planner="nav_follow")
_target_: ntt.model.planner.NavFollowPlanner  # the class
num_steps: 6                    # k plan waypoints
dt: 0.5                         # time between plan waypoints (s)
keep_offset: true               # keep the ego's lateral offset from the (road-level) path; false: drive onto the path
normal_step: 0.5                # half chord (m) of the path normals used by keep_offset
