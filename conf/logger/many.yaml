# CSV + TensorBoard + wandb (offline by default) at once.
defaults:                       # composition order (later entries override earlier ones)
  - csv                         # conf/logger/csv.yaml
  - tensorboard                 # conf/logger/tensorboard.yaml
  - wandb                       # conf/logger/wandb.yaml
