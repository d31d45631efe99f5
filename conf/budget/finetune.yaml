# @package _global_
# Fine-tuning a stage-2 checkpoint on a few real scenes (scripts/reproduce_paper.py, the
# ScenarioNet "fine-tuned" tables): the data set is tiny, so few epochs at the paper's small lr.
#   ntt-train experiment=table1_ntt budget=finetune data=scenarionet data.splits.train=[scene-0061.pkl] \
#     data.splits.val=[scene-0061.pkl] data.splits.test=[scene-0103.pkl] init_from=<stage-2 ckpt>
data:                           # DataModule keys
  batch_size: 8                   # samples per batch (~30 samples per real scene)
  num_workers: 0                  # load in the main process
budget_epochs:                  # epochs per stage
  perception: 0                   # (not used: fine-tuning is end to end)
  e2e: 6                          # fine-tuning epochs
trainer:                        # lightning Trainer arguments
  max_epochs: ${budget_epochs.${stage.name}}  # this stage's epochs
  log_every_n_steps: 1            # few steps: log every one
optim:                          # AdamW + warm-up + cosine
  lr: 1.0e-4                      # the paper's learning rate (small steps from a trained model)
  warmup_steps: 0                 # no warm-up
callbacks:                      # callbacks
  bev_pictures:                 # BEV pictures of validation samples
    num_samples: 1                # one picture per epoch
