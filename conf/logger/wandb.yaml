# Weights & Biases logger, OFFLINE unless you set WANDB_MODE=online (or override logger.wandb.mode).
# The run id is stored in <run dir>/wandb_id.txt, so a resumed run continues the same wandb run.
wandb:                          # logger key
  _target_: lightning.pytorch.loggers.WandbLogger  # the class
  save_dir: ${paths.output_dir} # files under <run dir>/wandb
  project: ntt                  # wandb project
  name: ${run_name}             # run display name
  group: ${name}                # groups the seeds / jobs of one experiment
  mode: ${oc.env:WANDB_MODE,offline}  # offline | online | disabled
  log_model: false              # checkpoints stay local
  tags: [ "${stage.name}" ]     # run tags
