# The whole model: ntt.model.ntt_model.NTTModel(encoder, map_decoder, agent_decoder, planner).
# Each part is its own group: model/encoder, model/map_decoder, model/agent_decoder, model/planner.
defaults:                       # composition order (later entries override earlier ones)
  - encoder: bev_raster         # sensor raster -> BEV tokens (conf/model/encoder)
  - map_decoder: maptr          # BEV -> map instances E_M (conf/model/map_decoder)
  - agent_decoder: detr         # BEV -> agents E_A + motion (conf/model/agent_decoder)
  - planner: ntt                # ntt | no_target | target_emb | target_cmd | vad (conf/model/planner)
  - _self_

_target_: ntt.model.ntt_model.NTTModel  # the class instantiated with the four parts above
dim: 64                         # token width D of the encoder, both decoders and the planner (each part reads ${model.dim})
