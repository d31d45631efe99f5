# Lightning Trainer with DistributedDataParallel over every visible GPU (paper: 4 GPUs, batch 1 each).
# On CPU processes (gloo; what tests/test_train.py runs): trainer=ddp trainer.accelerator=cpu
# trainer.devices=2 trainer.precision=32-true trainer.sync_batchnorm=false (SyncBatchNorm is GPU-only).
defaults:                       # composition order (later entries override earlier ones)
  - gpu                         # start from conf/trainer/gpu.yaml
  - _self_

devices: -1                     # all visible GPUs
strategy: ddp                   # one process per GPU; metrics are summed across them
num_nodes: 1                    # machines
sync_batchnorm: true            # BatchNorm statistics over all GPUs
use_distributed_sampler: true   # shard the data between processes
