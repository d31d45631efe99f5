# Raster scene encoder (CPU default size): ResNet-style CNN over the 8-channel sensor raster,
# 120 x 60 cells -> 15 x 8 = 120 BEV tokens. Paper-size variant: model/encoder=bev_raster_paper.
_target_: ntt.model.encoder.BEVRasterEncoder  # the class
in_channels: 8                  # raster channels: drivable, dividers, boundaries, crossings, 4 occupancy frames
dim: ${model.dim}               # token width D (conf/model/default.yaml: one value for every part)
widths: [32, 64, 64]            # channels of each ResNet stage
strides: [2, 2, 1]              # stride of each stage's first block (total stride = stem_stride * product = 8)
blocks_per_stage: 1             # BasicBlocks per stage
stem_stride: 2                  # stride of the 3x3 stem convolution
pos_scale: 1.0                  # sine positional encoding: highest frequency 1 / pos_scale rad per meter
x_range: [-30.0, 30.0]          # BEV range covered by the raster, longitudinal (m, ego frame)
y_range: [-15.0, 15.0]          # BEV range covered by the raster, lateral (m, ego frame)
map_stride: 4                   # stride of bev_map (2 m cells), which the decoders sample and the proposals are dense on
                                # (null: the tokens' 8; with proposals val map mAP 0.34 at 4 vs 0.18 at 8: docs/benchmarks.md)
channels_last: true             # NHWC memory layout for the CNN (same function; ~1.2x faster on CPU)
