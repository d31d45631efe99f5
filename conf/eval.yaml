# ntt-eval: evaluate a checkpoint on the test split with the config saved beside it.
#   ntt-eval ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
defaults:                       # composition order (later entries override earlier ones)
  - paths: default              # where logs live (conf/paths)
  - hydra: default              # run directory layout (conf/hydra)
  - _self_

task_name: eval                 # first level of the run directory
ckpt_path: ???                  # the checkpoint to evaluate (required)
name: eval                      # names the run directory (with the seed)
seed: 0                         # seed_everything before evaluation
run_name: ${name}_seed${seed}   # run directory name (deterministic)
split: test                     # the split to evaluate: test or val
overrides: {}                   # keys merged over the saved run config, e.g. {data: {batch_size: 2}}
trainer:                        # Trainer settings for evaluation
  accelerator: auto             # cpu / gpu / auto
  devices: 1                    # evaluate on one device (metrics are exact there)
  logger: false                 # no logger: the table is printed and saved
