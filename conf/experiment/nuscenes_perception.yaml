# @package _global_
# Stage 1 (perception and prediction) on nuScenes v1.0-trainval, the VAD protocol (conf/data/nuscenes.yaml):
# the 700 official train scenes, validation on the 150 val scenes. Needs the extra ntt[nuscenes] and a data root:
#   NUSCENES_DATAROOT=/data/nuscenes ntt-train experiment=nuscenes_perception
# Then stage 2: ntt-train experiment=nuscenes_ntt. A quick look at v1.0-mini: data.reader.version=v1.0-mini
# data.splits.train=mini_train data.splits.val=mini_val data.splits.test=mini_val.
defaults:                       # composition order (later entries override earlier ones)
  - perception                    # stage 1 of every paper row (conf/experiment/perception.yaml)
  - override /data: nuscenes      # conf/data/nuscenes.yaml

name: nuscenes_perception         # run dir: logs/train/nuscenes_perception_seed<seed>
data:                           # conf/data/nuscenes.yaml
  reader:                       # NuScenesConfig (ntt/scenario/nuscenes/reader.py)
    version: v1.0-trainval        # the full data set (850 scenes with annotations)
  splits:                       # scene lists per split
    train: train                  # the devkit's official lists (create_splits_scenes)
    val: val                      # the 150 official val scenes
    test: val                     # the paper evaluates on val, as VAD
