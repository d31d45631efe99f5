# Raster scene encoder at paper size (ResNet-18 widths; the width D is model.dim: `model=paper` sets
# D = 256 with the paper-size decoders). Still 15 x 8 tokens: more capacity, not more tokens.
_target_: ntt.model.encoder.BEVRasterEncoder  # the class
in_channels: 8                  # raster channels: drivable, dividers, boundaries, crossings, 4 occupancy frames
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
widths: [64, 128, 256]          # channels of each ResNet stage
strides: [1, 2, 2]              # stride of each stage's first block (total stride = stem_stride * product = 8)
blocks_per_stage: 2             # BasicBlocks per stage (ResNet-18 depth)
stem_stride: 2                  # stride of the 3x3 stem convolution
pos_scale: 1.0                  # sine positional encoding: highest frequency 1 / pos_scale rad per meter
x_range: [-30.0, 30.0]          # BEV range covered by the raster, longitudinal (m, ego frame)
y_range: [-15.0, 15.0]          # BEV range covered by the raster, lateral (m, ego frame)
map_stride: null                # stride of bev_map, the map deformable attention samples (null: the tokens' 8; 4: one FPN level finer)
channels_last: true             # NHWC memory layout for the CNN (same function; ~1.2x faster on CPU)
