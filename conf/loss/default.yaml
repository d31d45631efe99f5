# The loss groups. Each group is its own file (conf/loss/<group>.yaml): {term name: LossTerm}.
# A term's weight is its `weight` argument; the group weights come from conf/stage.
defaults:                       # composition order (later entries override earlier ones)
  - map@map                     # L_map (conf/loss/map.yaml)
  - agent@agent                 # L_agent = detection + motion (conf/loss/agent.yaml)
  - target@target               # L_target (conf/loss/target.yaml)
  - plan@plan                   # L_plan = 1.0 col + 1.0 bd + 0.5 dir + 1.0 reg (conf/loss/plan.yaml)
  - _self_
