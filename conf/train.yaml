# ntt-train: the root config. Every component is a config group whose files name their class by
# `_target_` (the groups ARE the registry). Override on the command line, e.g.
#   ntt-train experiment=quickstart            ntt-train -m model/planner=ntt,no_target,vad
defaults:                       # composition order (later entries override earlier ones)
  - data: procedural            # data set + LightningDataModule (conf/data)
  - model: default              # NTTModel = encoder + map decoder + agent decoder + planner (conf/model)
  - loss: default               # loss groups map / agent / target / plan and their term weights (conf/loss)
  - stage: e2e                  # training stage: group weights w_m w_a w_t w_p, planner on/off (conf/stage)
  - suite: val                  # validation / test metrics, keys <split>/<subset>/<metric> (conf/suite)
  - trainer: cpu                # lightning Trainer (conf/trainer)
  - logger: csv                 # loggers, CSV always works (conf/logger)
  - callbacks: default          # checkpointing, progress bar, lr monitor, BEV pictures (conf/callbacks)
  - paths: default              # where logs, runs and data live (conf/paths)
  - hydra: default              # deterministic run / sweep directories (conf/hydra)
  - _self_                      # the keys below; the groups after it may override them
  - optional experiment: null   # a preset reproducing one row of the paper's tables (conf/experiment)
  - optional budget: null       # a training budget (data size, epochs, lr) over an experiment (conf/budget)
  - optional hparams_search: null  # an Optuna hyper-parameter search over an experiment (conf/hparams_search)
  - optional debug: null        # fast_dev_run / tiny-limits presets (conf/debug)

task_name: train                # first level of the run directory: ${paths.log_dir}/${task_name}/...
name: default                   # experiment name (the experiment files set it); names the run and sweep dirs
seed: 0                         # seed_everything(seed, workers=True)
run_name: ${name}_seed${seed}   # run directory name: deterministic (no timestamp) so resume=true finds it
init_from: null                 # warm start: a (perception) checkpoint's weights, keys reported
init_from_strict: true          # true: a tensor of another shape, or a missing / unexpected key outside
                                # model.planner (another model size), is an error naming the keys;
                                # false: load only the tensors that match, the rest keeps its init
resume: false                   # true: continue <run dir>/checkpoints/last.ckpt (metrics.csv history kept;
                                # a finished run trains nothing); or a path to a .ckpt
train: true                     # run trainer.fit
test: false                     # after training, evaluate the best checkpoint on the test split
optimized_metric: null          # what the job returns to a sweeper (conf/hparams_search sets it): a validation
                                # key val/... as logged, its value after the last validation epoch, or
                                # <checkpoint monitor>_best (e.g. val/loss_best): the best checkpoint's value
nav_points: ${data.sample.nav.num_points}  # m, navigation points after the start the model is built for (the data's)

optim:                          # AdamW + linear warm-up + cosine (ntt.lit.optim.OptimConfig)
  lr: 1.0e-4                    # peak learning rate (paper: 1e-4)
  weight_decay: 0.01            # AdamW weight decay (paper: 0.01)
  betas: [0.9, 0.999]           # AdamW betas
  warmup_steps: 500             # optimizer steps of linear warm-up (VAD: 500)
  warmup_ratio: 0.3333333       # warm-up starts at this fraction of lr (VAD: 1/3)
  min_lr_ratio: 1.0e-3          # the cosine ends at this fraction of lr
  implementation: auto          # AdamW kernel: fused (one kernel) | foreach | for_loop (reference) | auto: fused,
                                # or foreach under mixed precision with clipping (Lightning refuses fused there)
