# @package _global_
# Hyper-parameter search of stage 1 (perception and prediction; Optuna TPE through Hydra's Optuna
# sweeper): objective the validation loss w_m L_map + w_a L_agent, the perception stage's checkpoint
# monitor. The loss weights are not searched: they define the objective. One trial = one stage-1 training:
#   ntt-train -m hparams_search=perception experiment=quickstart_perception
# Sweep dir: ${paths.log_dir}/train/hparams_search/perception_<name>; trials in its subfolders 0, 1, ...
defaults:                       # composition order (later entries override earlier ones)
  - override /hydra/sweeper: optuna  # hydra_plugins.hydra_optuna_sweeper (package hydra-optuna-sweeper)

optimized_metric: val/loss_best # what a trial returns: the best checkpoint's val/loss (the monitored best)

hydra:                          # Hydra's settings (conf/hydra/default.yaml) for this search
  mode: MULTIRUN                # a search is a multirun, with or without -m
  sweep:                        # where the trials go
    dir: ${paths.log_dir}/${task_name}/hparams_search/${hydra.runtime.choices.hparams_search}_${name}  # one folder per search
  sweeper:                      # hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    direction: minimize         # lower loss is better
    study_name: perception      # Optuna study name (logged)
    storage: null               # in memory: the study lives as long as the command
    n_trials: 8                 # trials (stage-1 trainings), one after the other
    n_jobs: 1                   # trials launched at a time (one: 2 CPU cores)
    sampler:                    # Optuna sampler
      _target_: optuna.samplers.TPESampler  # tree-structured Parzen estimator
      seed: 0                   # the same command proposes the same trials
      n_startup_trials: 4       # random trials before TPE starts modelling
    params:                     # the search space: one Hydra override per key
      optim.lr: tag(log, interval(3.0e-4, 1.0e-2))  # peak learning rate (quickstart stage 1: 3e-3)
      optim.weight_decay: tag(log, interval(1.0e-3, 1.0e-1))  # AdamW weight decay (paper: 0.01)
      data.batch_size: choice(16, 32)  # samples per batch (quickstart: 32)
