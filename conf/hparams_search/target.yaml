# @package _global_
# Hyper-parameter search of the NTT planner's target classifier (Optuna TPE through Hydra's Optuna
# sweeper): the end-to-end stage, objective the validation target miss rate (% of samples whose
# chosen target is > 2 m from the GT 3 s end point). One trial = one stage-2 training; run it as
#   ntt-train -m hparams_search=target experiment=quickstart init_from=<stage-1 run>/checkpoints/last.ckpt
# The experiment's other keys stay (experiment=quickstart: the ego-status input, a LEAK, is on).
# Sweep dir: ${paths.log_dir}/train/hparams_search/target_<name>; trials in its subfolders 0, 1, ...
# (results.csv / .md with each trial's overrides and metrics, optimization_results.yaml: the best).
defaults:                       # composition order (later entries override earlier ones)
  - override /hydra/sweeper: optuna  # hydra_plugins.hydra_optuna_sweeper (package hydra-optuna-sweeper)

optimized_metric: val/all/target_miss  # what a trial returns: its last validation epoch's value (the
                                # checkpoint's monitor stays val/all/l2_stp3_avg, so there is no _best of it)

hydra:                          # Hydra's settings (conf/hydra/default.yaml) for this search
  mode: MULTIRUN                # a search is a multirun, with or without -m
  sweep:                        # where the trials go
    dir: ${paths.log_dir}/${task_name}/hparams_search/${hydra.runtime.choices.hparams_search}_${name}  # one folder per search
  sweeper:                      # hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    direction: minimize         # lower miss rate is better
    study_name: target          # Optuna study name (logged)
    storage: null               # in memory: the study lives as long as the command
    n_trials: 12                # trials (stage-2 trainings), one after the other
    n_jobs: 1                   # trials launched at a time (one: 2 CPU cores)
    sampler:                    # Optuna sampler
      _target_: optuna.samplers.TPESampler  # tree-structured Parzen estimator
      seed: 0                   # the same command proposes the same trials
      n_startup_trials: 5       # random trials before TPE starts modelling
    params:                     # the search space: one Hydra override per key
      stage.weights.target: tag(log, interval(0.05, 1.0))  # w_t, the target group's weight (conf/stage/e2e.yaml: 0.2)
      loss.target.target.mode: choice(bce, nll)  # L_target: bce (paper) | nll (DenseTNT) (conf/loss/target.yaml)
      model/planner/candidates: choice(cpu, dense)  # candidate preset: cpu (2 m spacing, ~260) | dense (1 m, ~1000)
      model.planner.teacher_forcing: choice(true, false)  # completion trained on the GT-nearest candidate | the predicted one
      optim.lr: tag(log, interval(1.0e-4, 3.0e-3))  # peak learning rate (quickstart: 1e-3)
