# @package _global_
# The training budget of scripts/reproduce_paper.py (default preset): Tables 1-3 with 3 seeds of
# 6 learned planners + 2 rule-based ones, the real-scene tables and the robustness sweep in
# <= 90 min on a 2-core CPU (docs/benchmarks.md). Combine with a paper-row experiment:
#   ntt-train experiment=perception budget=repro
#   ntt-train experiment=table1_ntt budget=repro init_from=logs/train/perception_seed0/checkpoints/last.ckpt
# The paper's own budget is the default (no budget): 60 epochs on the full default data set.
data:                           # data-set / DataModule keys (conf/data/procedural.yaml)
  name: repro                     # own cache folder data/repro-<hash8>
  num_train: 96                   # train scenarios (~32 key-frame samples each: ~3,000 samples)
  num_val: 12                     # validation scenarios (checkpoint selection)
  num_test: 48                    # test scenarios (held-out town style; ~1,500 samples, reported only)
  batch_size: 16                  # samples per batch
  num_workers: 0                  # load in the main process (loading is ~10x faster than a step on 2 cores)
budget_epochs:                  # epochs per stage (trainer.max_epochs reads the running stage's entry)
  perception: 4                   # stage 1
  e2e: 3                          # stage 2 (per planner and seed)
trainer:                        # lightning Trainer arguments (conf/trainer)
  max_epochs: ${budget_epochs.${stage.name}}  # this stage's epochs
  log_every_n_steps: 20           # logging interval (optimizer steps)
optim:                          # AdamW + warm-up + cosine (OptimConfig)
  lr: 1.0e-3                      # 10x the paper's 1e-4 (which is for 60 epochs): a short run needs bigger steps
  warmup_steps: 50                # linear warm-up (VAD: 500 of a much longer run)
callbacks:                      # callbacks (conf/callbacks/default.yaml)
  bev_pictures:                 # BEV pictures of validation samples
    num_samples: 2                # two pictures per epoch
