# L_plan = 1.0 L_col + 1.0 L_bd + 0.5 L_dir + 1.0 L_reg (VAD's planning constraints + imitation).
collision:                      # keep away from the predicted agents' futures
  _target_: ntt.losses.planning_loss.PlanCollisionLoss  # the class
  weight: 1.0                   # term weight
  alpha: 3.0                    # penalty alpha - d below this distance (m)
  mode: distance                # distance (NTT_METHOD.md) | lateral_longitudinal (VAD's code)
  lateral: 1.5                  # lateral threshold of lateral_longitudinal mode (m)
  longitudinal: 3.0             # longitudinal threshold of lateral_longitudinal mode (m)
  score_threshold: 0.5          # only predicted agents with class score >= this
  agent_classes: [0]            # agent classes considered (0 vehicle)
  detach_perception: true       # the planning losses do not move the perception outputs
boundary:                       # stay inside the predicted road boundaries
  _target_: ntt.losses.planning_loss.PlanBoundaryLoss  # the class
  weight: 1.0                   # term weight
  alpha: 1.0                    # penalty alpha - d below this distance (m)
  score_threshold: 0.5          # only predicted boundaries with class score >= this
  boundary_class: 1             # map class of road boundaries
  stop_after_crossing: true     # VAD: zero the steps after the plan crosses a boundary
  detach_perception: true       # the planning losses do not move the perception outputs
direction:                      # follow the direction of the nearest predicted lane divider
  _target_: ntt.losses.planning_loss.PlanDirectionLoss  # the class
  weight: 0.5                   # term weight
  max_distance: 2.0             # ignore steps with no divider within this distance (m)
  min_motion: 1.0               # ignore plans whose end point is closer to the ego than this (m)
  min_step: 1.0e-3              # ignore steps shorter than this (m)
  score_threshold: 0.5          # only predicted dividers with class score >= this
  divider_class: 0              # map class of lane dividers
  detach_perception: true       # the planning losses do not move the perception outputs
regression:                     # L1 imitation of the GT plan
  _target_: ntt.losses.planning_loss.PlanRegressionLoss  # the class
  weight: 1.0                   # term weight
