# The suite of training validation / test (ntt.lit.module.NTTLitModule, logged <split>/<subset>/<metric>):
# the full suite's settings (suite/full.yaml) with fewer subsets and metrics, to keep validation short.
defaults:                       # composition order (later entries override earlier ones)
  - full                        # conf/suite/full.yaml (ego box, ...)
  - _self_
collision_modes: [box]          # exact boxes only (col_box_*)
perception: false               # no map / detection / motion AP (the losses are logged)
subsets: [all, turning]         # all samples and the turning subset (LEAK-selected; Table 3)
