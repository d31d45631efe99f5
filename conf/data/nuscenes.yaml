# nuScenes itself (ntt.scenario.nuscenes), read through nuscenes-devkit: pip install -e '.[nuscenes]'
# (docs/nuscenes.md). The VAD protocol by default: the official scene lists, samples from each
# scene's first key frame with 6 future key frames (fut_valid_flag), the ego track at the LiDAR origin,
# the ego status from the CAN bus. Use: data=nuscenes data.reader.dataroot=/data/nuscenes
defaults:
  - procedural                  # loading and building keys as conf/data/procedural.yaml
  - _self_

name: nuscenes                  # names the cache folder <name>-<hash8>
source: nuscenes                # read a nuScenes data root instead of generating towns
splits:                         # per split: an official list of the devkit (create_splits_scenes) or scene names
  train: mini_train             # v1.0-mini's 8 training scenes (v1.0-trainval: train, 700 scenes)
  val: mini_val                 # v1.0-mini's 2 validation scenes (v1.0-trainval: val, 150 scenes)
  test: mini_val                # the paper evaluates on val, as VAD (v1.0-trainval: val)
reader:                         # NuScenesConfig overrides (ntt/scenario/nuscenes/reader.py)
  dataroot: ${oc.env:NUSCENES_DATAROOT,""}  # the nuScenes folder: v1.0-*/, maps/expansion/ (v1.3), can_bus/, samples/
  version: v1.0-mini            # v1.0-mini | v1.0-trainval
  reference: lidar              # the ego track point: lidar (VAD's planning frame) | rear_axle (the devkit's ego pose)
  route_source: logged          # logged (the drive, start to end) | can_bus (the route message) | latlon (route_file)
  route_file: ""                # latlon: JSON {scene name: [[lat, lon], ...]}
  can_bus: true                 # EGO STATUS (LEAK) from the CAN bus; a scene without it falls back to the poses (flagged)
  cameras: true                 # carry the six cameras' files and calibration per key frame
sample:                         # SampleConfig overrides over procedural.yaml's
  pad_history: true             # VAD's fut_valid_flag: every key frame with 6 future key frames, the first 3 of a
                                # scene with padded history (ego_history_mask); 5,119 of val's 6,019 samples
  status_window_s: 1.0          # EGO STATUS (LEAK) where a scene has no CAN bus: a fit to the last 1 s of poses
num_train: null                 # (procedural only)
num_val: null                   # unused: the scene lists above define the splits
num_test: null                  # unused: the scene lists above define the splits
styles: null                    # (procedural only)
town: null                      # (procedural only)
traffic: null                   # (procedural only)
