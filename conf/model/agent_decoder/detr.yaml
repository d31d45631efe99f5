# DETR-style agent decoder + VAD-style interaction and motion head (CPU default size)
# -> agent_logits, agent_box, agent_vel, E_A, motion_modes, motion_scores.
# Paper-size variant: model/agent_decoder=detr_paper.
_target_: ntt.model.agent_decoder.AgentDecoder  # the class
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
num_queries: 32                 # Q_a agent queries (paper: 300)
num_layers: 2                   # detection decoder layers (paper: 6)
num_interaction_layers: 1       # agent-agent + agent-map layers producing E_A
num_heads: 4                    # attention heads
ffn_dim: 128                    # FFN hidden width
dropout: 0.0                    # dropout in attention / FFN
cross_attention: deformable     # deformable: sample the BEV map around each reference centre | global: attend to every BEV token
num_sample_points: 4            # K samples per head of deformable attention
iterative_refine: true          # each layer's box head moves the reference centre for the next layer
aux_outputs: true               # every layer's detections for deep supervision (per-layer matched losses)
proposals: true                 # two-stage queries: dense CenterNet-style centre proposals on bev_map give the reference centres (loss agent_prop_*)
proposal_upsample: 1            # proposal cells per bev_map cell and axis (2: 1 m proposal cells on the 2 m map)
num_modes: 6                    # N_a motion modes per agent
future_steps: 6                 # motion steps (0.5 s apart, 3 s)
pos_scale: 1.0                  # sine encoding of positions: highest frequency 1 / pos_scale rad per meter
x_range: [-30.0, 30.0]          # BEV range (m): box centres are a sigmoid over it, longitudinal
y_range: [-15.0, 15.0]          # BEV range (m), lateral
