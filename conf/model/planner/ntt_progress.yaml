# NTT with the progress prior, the quickstart's planner (conf/experiment/quickstart.yaml): the
# target head also reads each candidate's arc length along the navigation path minus v * 3 s.
# LEAK (ego status): it needs model.planner.use_ego_status=true.
defaults:                       # Hydra defaults list
  - ntt                         # conf/model/planner/ntt.yaml: everything else
  - _self_                      # this file after it
progress_prior: ${.path_features}  # on with the path features (model.planner.path_features=false, a choice of the target
                                # search, turns both off); quickstart, 2 seeds: test target miss 38.8 / 37.0 -> 24.7 / 32.6 %,
                                # val 34.4 / 29.3 -> 16.8 / 23.0 %
