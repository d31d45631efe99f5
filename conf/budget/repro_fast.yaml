# @package _global_
# scripts/reproduce_paper.py --fast: the whole pipeline on a small data set for a quick look
# (about 10 min on a 2-core CPU; numbers are NOT comparable with the default preset's).
defaults:                       # composition order
  - repro                         # every key of conf/budget/repro.yaml, then these
  - _self_

data:                           # data-set keys
  name: repro_fast                # own cache folder
  num_train: 24                   # train scenarios
  num_val: 4                      # validation scenarios
  num_test: 12                    # test scenarios (held-out style)
budget_epochs:                  # epochs per stage
  perception: 2                   # stage 1
  e2e: 1                          # stage 2
