# Lightning Trainer on one GPU: the CPU settings with another accelerator and mixed precision.
defaults:                       # composition order (later entries override earlier ones)
  - cpu                         # start from conf/trainer/cpu.yaml
  - _self_

accelerator: gpu                # device type
devices: 1                      # number of GPUs
precision: bf16-mixed           # bfloat16 autocast (32-true for exact comparisons)
