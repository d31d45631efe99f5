# TensorBoard logger: <run dir>/tensorboard; BEV pictures go there as images.
tensorboard:                    # logger key
  _target_: lightning.pytorch.loggers.TensorBoardLogger  # the class
  save_dir: ${paths.output_dir} # the run directory
  name: ""                      # no extra level
  version: tensorboard          # fixed sub-directory (resume continues it)
  default_hp_metric: false      # no placeholder hp_metric
