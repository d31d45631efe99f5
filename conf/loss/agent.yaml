# L_agent = 3-D detection (focal classes + L1 box / velocity) + motion (minFDE-mode L1 + focal
# over the mode scores). Both use the same Hungarian matching (AgentMatcher defaults).
detection:                      # term name
  _target_: ntt.losses.agent_loss.AgentDetectionLoss  # the class
  cls_weight: 2.0               # focal classification sub-term weight
  box_weight: 0.25              # L1 box sub-term weight
  vel_weight: 0.25              # L1 velocity sub-term weight
  gamma: 2.0                    # focal gamma
  no_object_weight: 1.0         # focal weight of the no-object class
  proposal_heat_weight: 1.0     # heatmap sub-term of the dense proposals (agent_prop_heat; with model.agent_decoder.proposals)
  proposal_ctr_weight: 5.0      # centre sub-term of the dense proposals (agent_prop_ctr; normalized L1)
  proposal_sigma: 1.0           # Gaussian radius (m) of the proposal heatmap targets around each agent centre
motion:                         # term name
  _target_: ntt.losses.motion_loss.MotionLoss  # the class
  reg_weight: 0.2               # L1 of the minFDE mode sub-term weight
  cls_weight: 0.2               # mode-score classification sub-term weight
  gamma: 2.0                    # focal gamma of the mode classification (0: cross-entropy)
