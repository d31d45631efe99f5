# The embedded default data set: procedural towns (ntt.scenario.procedural), built into shards by
# `ntt-data` and served by NTTDataModule (ntt-train instantiates this group). Data-set keys below
# are read by ntt.data.splits (the one place where they become dataclasses); a section
# (town / traffic / sample) holds overrides of the dataclass defaults, any field may be set.
_target_: ntt.data.datamodule.NTTDataModule  # the class ntt-train instantiates
# --- loading (not part of the cache's identity) ---
data_dir: null                  # the cache folder with train/ val/ test/; null: <cache_root>/<name>-<hash8>
batch_size: 32                  # samples per batch
num_workers: 2                  # DataLoader worker processes (0: load in the main process)
pin_memory: false               # page-locked batches (set true on a GPU)
persistent_workers: false       # keep workers alive between epochs
seed: ${oc.select:seed,0}       # seeds the training shuffle (the run's seed where there is one)
verify: true                    # check every shard's sha256 against the manifest when a split opens
# --- building (not part of the cache's identity) ---
cache_root: ${paths.data_dir}   # where data sets live (conf/paths: <repo>/data)
workers: null                   # scenario-building processes; null: every CPU of this process
shard_size: 1024                # a shard is closed after the scenario that brings it to this many samples
# --- the data set (hashed: a change rebuilds the split it affects) ---
name: procedural                # names the cache folder <name>-<hash8>
source: procedural              # procedural | scenarionet
skip_bad: false                 # false: a scenario that fails (DataError) stops the build; true: skip it, listed in the manifest
num_train: 240                  # scenarios per split (~34 key-frame samples each at 20 s); CPU quickstart size
num_val: 32                     # validation scenarios
num_test: 48                    # test scenarios (held-out town style)
seed_base:                      # scenario i of a split uses seed seed_base[split] + i; the ranges must not overlap
  train: 0                     # training seeds 0, 1, ...
  val: 1000000                 # validation seeds
  test: 2000000                # test seeds
styles:                         # TownStyle preset per split (ntt/scenario/procedural/style.py): default | heldout
  train: default               # training towns
  val: default                 # validation towns (same style, other seeds)
  test: heldout                 # test towns come from a style never seen in training
town:                           # TownStyle overrides over every split's preset (ntt/scenario/procedural/style.py), e.g.
  left_hand_share: 0.5          # share of left-hand-traffic towns (the right-hand town reflected, ntt.scenario.mirror;
                                # nuScenes: Singapore drives on the left, Boston on the right); 0.0: right-hand only
traffic:                        # TrafficConfig overrides (ntt/scenario/procedural/style.py; its defaults: 30 vehicles, 30 parked, 48 pedestrians, 3 roadworks, 3 bicycle racks, mostly near the ego), e.g.
  duration_s: 20.0              # scenario length (s)
sample:                         # SampleConfig overrides (ntt/sample/config.py): nested nav / raster / map
  status_window_s: 0.0          # EGO STATUS (LEAK) estimate: 0, two-step finite differences of the exact simulated track;
                                # > 0: a quadratic fit to the last status_window_s of the track (logged poses: scenarionet.yaml)
  nav:                          # NavConfig (ntt/sample/config.py)
    num_points: 10              # m: navigation points after the start point (paper: 10, 5 m apart)
    noise: true                 # meter-level route error (lateral bias, shift, jitter); false: exact road path
  cameras:                      # CameraConfig (ntt/sample/config.py): six surround camera images per sample
    enabled: false              # true: cam_images (6 x 3 x 96 x 176 uint8, ~300 KB a sample), cam_intrinsics, cam_to_ego
  raster:                       # RasterConfig (ntt/sample/config.py)
    motion_compensated: true    # history agent frames in the t0 ego frame (false: each in its own ego frame)
    noise: true                 # sensor effects (occlusion, misses, false boxes, position noise, worn paint)
