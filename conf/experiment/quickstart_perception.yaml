# @package _global_
# Quickstart, stage 1 (perception and prediction: w_m 1.0, w_a 0.25, planner off) on a small
# procedural data set, sized so that the whole quickstart (data, stage 1, stage 2, test) takes
# <= 10 min on a 2-core CPU (scripts/quickstart.sh; measured in docs/benchmarks.md). Not a paper
# row. Stage 2 (experiment=quickstart) includes this file and shares its data / optimiser keys.
#   ntt-train experiment=quickstart_perception && ntt-train experiment=quickstart
defaults:                       # composition order (later entries override earlier ones)
  - override /stage: perception   # conf/stage/perception.yaml
  - override /trainer: cpu        # conf/trainer/cpu.yaml

name: quickstart_perception       # run dir: logs/train/quickstart_perception_seed<seed>
data:                           # data-set / DataModule keys (conf/data/procedural.yaml)
  name: quickstart                # own cache folder data/quickstart-<hash8> (not the default data set's)
  num_train: 64                   # train scenarios (20 s, 32 key-frame samples each: 2048 samples)
  num_val: 8                      # validation scenarios (choose checkpoints / settings on these)
  num_test: 12                    # test scenarios (held-out town style; reported, never tuned on)
  batch_size: 32                  # samples per batch (32 with 3 + 6 epochs beat 16 with 2 + 4 on val L2, 0.84
                                  # vs 0.91 m, in about the same time: docs/benchmarks.md)
  num_workers: 0                  # load in the main process: loading is ~10x faster than a step, and a
                                  # worker would take a core from the 2 the training step uses
trainer:                        # lightning Trainer arguments (conf/trainer)
  max_epochs: 3                   # stage-1 epochs (perception gets the rest of its training in stage 2)
  log_every_n_steps: 10           # logging interval (optimizer steps)
optim:                          # AdamW + warm-up + cosine (OptimConfig)
  lr: 3.0e-3                      # 30x the paper's 1e-4 (which is for 60 epochs): a short run needs bigger steps (val map
                                  # mAP 0.11 vs 0.07 at 1e-3 after 6 epochs: docs/benchmarks.md); stage 2 sets its own
  warmup_steps: 25                # linear warm-up over the first ~0.4 epoch (VAD: 500 of a much longer run)
callbacks:                      # callbacks (conf/callbacks/default.yaml)
  bev_pictures:                 # BEV pictures of validation samples
    num_samples: 2                # two pictures per epoch (default 4; fewer keep validation short)
suite:                          # validation metrics (conf/suite/val.yaml)
  perception: true              # map / detection AP and motion each epoch: the perception learning curve
