# Lightning Trainer on the CPU (lightning.pytorch.Trainer; every key is a Trainer argument).
_target_: lightning.pytorch.Trainer  # the class
default_root_dir: ${paths.output_dir}  # the run directory
accelerator: cpu                # device type
devices: 1                      # number of devices
max_epochs: 60                  # epochs (paper: 60)
gradient_clip_val: 35.0         # clip the gradient norm (VAD: 35)
gradient_clip_algorithm: norm   # clip by the global norm
precision: 32-true              # numeric precision
deterministic: false            # true: deterministic algorithms (exact resume / reproducibility; slower)
check_val_every_n_epoch: 1      # validate (and compute the planning metrics) every epoch
log_every_n_steps: 10           # logging interval in optimizer steps
num_sanity_val_steps: 0         # skip the sanity validation (the first epoch validates anyway)
benchmark: false                # cudnn.benchmark (off: deterministic-friendly)
