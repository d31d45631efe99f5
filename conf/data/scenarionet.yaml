# Real scenes in ScenarioNet format (ntt.scenario.scenarionet): the .pkl files listed per split.
# With the two nuScenes-mini scenes shipped in shared/ both are in `test` (~30 samples each):
# there is nothing to train on, it is an evaluation / sanity set. Use: data=scenarionet.
defaults:
  - procedural                  # loading and building keys as conf/data/procedural.yaml
  - _self_

name: scenarionet               # names the cache folder <name>-<hash8>
source: scenarionet             # read .pkl files instead of generating towns
dir: ${oc.env:NTT_SHARED_DATA,../shared/data}/scenarionet_nuscenes_mini  # the .pkl folder; relative: to the repo root
splits:                         # file names (in dir) per split
  train: []                    # no real scenes for training by default
  val: []                      # none for validation
  test: [scene-0061.pkl, scene-0103.pkl]  # both shared nuScenes scenes
reader: {}                      # ScenarioNetConfig overrides (ntt/scenario/scenarionet.py), e.g. default_lane_width_m
sample:                         # SampleConfig overrides over procedural.yaml's
  status_window_s: 1.0          # EGO STATUS (LEAK) from a quadratic fit to the last 1 s of logged poses: their two-step
                                # differences swing the acceleration by +-9 m/s^2 (quickstart model, real L2 1.320 -> 0.821 m)
num_train: null                 # (procedural only)
num_val: null                   # unused: the file lists above define the splits
num_test: null                  # unused: the file lists above define the splits
styles: null                    # (procedural only)
town: null                      # (procedural only)
traffic: null                   # (procedural only)
