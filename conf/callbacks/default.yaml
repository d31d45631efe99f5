# Callbacks (each instantiated by `_target_`).
model_checkpoint:               # best checkpoint by the stage's validation metric, plus last.ckpt
  _target_: ntt.lit.model_checkpoint.ConsistentCheckpoint  # ModelCheckpoint whose best / last files agree after a kill
  dirpath: ${paths.output_dir}/checkpoints  # checkpoints of this run (config.yaml is saved beside)
  filename: "best-epoch{epoch:03d}"  # best checkpoint name
  auto_insert_metric_name: false    # keep the file name as written
  monitor: ${stage.monitor}     # val/all/l2_stp3_avg (e2e) or val/loss (perception)
  mode: ${stage.monitor_mode}   # min
  save_top_k: 1                 # keep the best one
  save_last: true               # last.ckpt, what resume=true continues from
  every_n_epochs: 1             # check every epoch
rich_progress_bar:              # progress bar
  _target_: lightning.pytorch.callbacks.RichProgressBar  # the class
lr_monitor:                     # logs the learning rate (lr-AdamW / lr)
  _target_: lightning.pytorch.callbacks.LearningRateMonitor  # the class
  logging_interval: step        # every optimizer step
bev_pictures:                   # BEV pictures of validation samples (wandb / tensorboard, else PNG)
  _target_: ntt.lit.logging.BEVPictures  # the class
  out_dir: ${paths.output_dir}/bev  # PNG folder when no picture logger is active
  num_samples: 4                # samples of the first validation batch
  every_n_epochs: 1             # how often
  score: 0.5                    # class-score threshold of the decoded map / agents drawn
training_throughput:            # train/samples_per_s each epoch: median over the steps of batch / step wall time
  _target_: ntt.lit.throughput.TrainingThroughput  # the class
  warmup: 5                     # steps left out at the start of each epoch (set-up, first batch)
