# @package _global_
# One training batch and one validation batch, no checkpoints, no loggers: does it run?
trainer:                        # lightning Trainer arguments (conf/trainer)
  fast_dev_run: true            # 1 batch of train / val (Lightning disables checkpoints and loggers)
  max_epochs: 1                 # one epoch
