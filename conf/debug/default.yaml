# @package _global_
# Tiny limits for debugging: 2 epochs of 2 batches, deterministic, anomaly detection.
trainer:                        # lightning Trainer arguments (conf/trainer)
  max_epochs: 2                 # two epochs (checkpointing and resume are exercised)
  limit_train_batches: 2        # batches per training epoch
  limit_val_batches: 1          # batches per validation
  limit_test_batches: 1         # batches per test
  log_every_n_steps: 1          # log every step
  deterministic: true           # deterministic algorithms
  detect_anomaly: true          # NaN / inf check in backward
optim:                          # AdamW + warm-up + cosine (OptimConfig)
  warmup_steps: 1               # warm-up must fit into the few steps
