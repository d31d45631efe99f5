# MapTR-style map decoder at paper size (VAD / NTT: 100 instances x 20 points, 6 layers; D = 256 with `model=paper`).
_target_: ntt.model.map_decoder.MapDecoder  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_queries: 100                # Q_m map instance queries
num_points: 20                  # points per decoded element (the Sample's 20)
points_per_query: 1             # one query per point (MapTR)
num_layers: 6                   # decoder layers
num_heads: 8                    # attention heads
ffn_dim: 512                    # FFN hidden width
dropout: 0.1                    # dropout in attention / FFN
iterative_refine: true          # per-layer reference-point refinement
cross_attention: deformable     # sample the BEV map around each reference point (MapTR) | global
num_sample_points: 4            # K samples per head of deformable attention (MapTR: 4)
aux_outputs: true               # every layer's prediction for deep supervision (MapTR)
proposals: false                # two-stage queries from dense proposals (the CPU default); false: learnt queries, as MapTR / VAD
proposal_upsample: 1            # proposal cells per bev_map cell and axis (2: 1 m proposal cells on the 2 m map)
pos_scale: 1.0                  # sine encoding of reference points: highest frequency 1 / pos_scale rad per meter
x_range: [-30.0, 30.0]          # BEV range (m): points are a sigmoid over it, longitudinal
y_range: [-15.0, 15.0]          # BEV range (m), lateral
