# @package _global_
# Quickstart: a small end-to-end NTT run on the CPU in minutes (not a paper row): a few procedural
# scenarios, the CPU-size model, 3 epochs, from scratch (no stage 1).
#   ntt-train experiment=quickstart
defaults:                       # composition order (later entries override earlier ones)
  - override /model/planner: ntt  # conf/model/planner/ntt.yaml
  - override /stage: e2e          # all loss groups
  - override /trainer: cpu        # conf/trainer/cpu.yaml

name: quickstart                  # run dir: logs/train/quickstart_seed<seed>
data:                           # data-set / DataModule keys (conf/data)
  num_train: 16                   # scenarios per split (small)
  num_val: 4                      # validation scenarios
  num_test: 4                     # test scenarios (held-out town style)
  batch_size: 8                   # samples per batch
trainer:                        # lightning Trainer arguments (conf/trainer)
  max_epochs: 3                   # a few epochs
  log_every_n_steps: 5            # log often
optim:                          # AdamW + warm-up + cosine (OptimConfig)
  warmup_steps: 20                # warm-up fits the short run
