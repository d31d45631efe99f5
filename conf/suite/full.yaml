# The full evaluation suite (ntt.metrics.suite.EvalSuite): every metric on every subset. ntt-eval's
# default (conf/eval.yaml); the smaller suite of training validation / test builds on it (suite/val.yaml).
ego_length: 4.084               # ego box length (m, nuScenes ego; ntt.vocabulary.EGO_LENGTH)
ego_width: 1.85                 # ego box width (m, nuScenes ego; ntt.vocabulary.EGO_WIDTH)
collision_modes: [box, vad]     # box: exact oriented boxes; vad: VAD's occupancy grid
perception: true                # also map AP, detection AP and motion metrics
subsets: [all, turning, decision, straight, cmd_right, cmd_left, cmd_straight]  # ntt.metrics.subsets.SUBSETS (turning / cmd_*: LEAK-selected)
target: true                    # target_err / target_miss where the planner outputs a target point
exit_radius_m: 2.5              # exit_*: a plan ending farther than this from every exit lane ends in no exit (m)
exit_separation_m: 1.0          # ... or one ending less than this nearer one exit than the next (m)
