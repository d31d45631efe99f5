# ntt-data / ntt-stats / ntt-viz-sample: build, summarise and draw the data sets.
#   ntt-data                                  # every split of data=procedural into paths.data_dir
#   ntt-data split=train data.num_train=500   # one split, another size (only that split is rebuilt)
#   ntt-data data=scenarionet                 # the real nuScenes-mini scenes (test split)
#   ntt-stats            ntt-viz-sample split=test viz.num=4
defaults:
  - data: procedural            # the data set (conf/data); its loader keys are unused here
  - paths: default              # where data sets and logs live (conf/paths)
  - hydra: default              # run directory layout (conf/hydra)
  - _self_

task_name: data                 # first level of the run directory (logs/data/...)
name: ${data.name}              # names the run / sweep directories
run_name: ${data.name}          # run directory name (deterministic)
split: all                      # all | train | val | test
rebuild: false                  # true: rebuild even a matching cache (e.g. after a CacheError)
progress: true                  # rich progress bar while building
stats:                          # ntt-stats
  out: null                     # ntt-stats writes stats.json / stats.md here; null: the data folder
viz:                            # ntt-viz-sample
  num: 8                        # ntt-viz-sample: samples drawn per split, evenly spaced over the split
  out: null                     # PNG folder; null: <data folder>/viz
