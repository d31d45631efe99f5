# The model at paper size (VAD / NTT): D = 256, the paper-size encoder and decoders, the default planner.
#   ntt-train experiment=table1_ntt model=paper data=procedural_paper
defaults:                       # composition order (later entries override earlier ones)
  - default                     # conf/model/default.yaml (the class, the planner)
  - override encoder: bev_raster_paper  # ResNet-18 widths (conf/model/encoder/bev_raster_paper.yaml)
  - override map_decoder: maptr_paper   # 100 instances x 20 points, 6 layers (conf/model/map_decoder)
  - override agent_decoder: detr_paper  # 300 queries, 6 layers (conf/model/agent_decoder)
  - _self_

dim: 256                        # token width D of every part (the paper's)
