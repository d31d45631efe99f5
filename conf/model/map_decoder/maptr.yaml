# MapTR-style map decoder (CPU default size): Q_m instance x point queries, decoupled
# self-attention, cross-attention to the BEV tokens -> map_logits, map_points, E_M.
# Paper-size variant: model/map_decoder=maptr_paper.
_target_: ntt.model.map_decoder.MapDecoder  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_queries: 32                 # Q_m map instance queries (paper: 100)
num_points: 20                  # points per decoded element (the Sample's 20)
points_per_query: 4             # consecutive points regressed by one point query (1 = MapTR; 4 = 4x fewer tokens on CPU)
num_layers: 2                   # decoder layers (paper: 6)
num_heads: 4                    # attention heads
ffn_dim: 128                    # FFN hidden width
dropout: 0.0                    # dropout in attention / FFN
iterative_refine: true          # per-layer reference-point refinement (false: one point head after the last layer)
cross_attention: deformable     # deformable: sample the BEV map around each reference point | global: attend to every BEV token
num_sample_points: 4            # K samples per head of deformable attention
aux_outputs: true               # every layer's prediction for deep supervision (per-layer matched losses)
proposals: true                 # two-stage queries: dense CenterNet-style proposals on bev_map give the initial points (loss map_prop_*;
                                # val map mAP 0.34 vs 0.11 learnt references after 6 quickstart epochs: docs/benchmarks.md)
proposal_upsample: 1            # proposal cells per bev_map cell and axis (2: 1 m proposal cells on the 2 m map; quickstart
                                # stage 1, 3 epochs: val map mAP 0.185 vs 0.211, dividers up, crossings down: docs/benchmarks.md)
pos_scale: 1.0                  # sine encoding of reference points: highest frequency 1 / pos_scale rad per meter
x_range: [-30.0, 30.0]          # BEV range (m): points are a sigmoid over it, longitudinal
y_range: [-15.0, 15.0]          # BEV range (m), lateral
