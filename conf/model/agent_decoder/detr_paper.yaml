# Agent decoder at paper size (VAD / NTT: 300 queries, 6 layers; D = 256 with `model=paper`).
_target_: ntt.model.agent_decoder.AgentDecoder  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_queries: 300                # Q_a agent queries
num_layers: 6                   # detection decoder layers
num_interaction_layers: 1       # agent-agent + agent-map layers producing E_A (VAD: 1)
num_heads: 8                    # attention heads
ffn_dim: 512                    # FFN hidden width
dropout: 0.1                    # dropout in attention / FFN
cross_attention: deformable     # sample the BEV map around each reference centre (Deformable DETR, VAD) | global
num_sample_points: 4            # K samples per head of deformable attention
iterative_refine: true          # each layer's box head moves the reference centre for the next layer
aux_outputs: true               # every layer's detections for deep supervision
proposals: false                # two-stage queries from dense centre proposals (the CPU default); false: learnt queries, as VAD
proposal_upsample: 1            # proposal cells per bev_map cell and axis (2: 1 m proposal cells on the 2 m map)
num_modes: 6                    # N_a motion modes per agent
future_steps: 6                 # motion steps (0.5 s apart, 3 s)
pos_scale: 1.0                  # sine encoding of positions: highest frequency 1 / pos_scale rad per meter
x_range: [-30.0, 30.0]          # BEV range (m): box centres are a sigmoid over it, longitudinal
y_range: [-15.0, 15.0]          # BEV range (m), lateral
