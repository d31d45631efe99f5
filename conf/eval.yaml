# ntt-eval: evaluate a checkpoint with the full evaluation suite (ntt.metrics.suite.EvalSuite).
#   ntt-eval ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
#   ntt-eval ckpt_path=<perception ckpt> planner=nav_follow        # a rule-based planner on its perception
#   ntt-eval ckpt_path=... perturbation.lateral_m=5                 # a wrong navigation path at test time
#   ntt-eval ckpt_path=... perturbation.exit_swap=true              # the counterfactual route (decision samples)
#   ntt-eval ckpt_path=... data=scenarionet data.dir=<pkl folder>   # another data set (conf/data group)
# The checkpoint's saved config may name only ntt classes (checked before anything is built).
defaults:                       # composition order (later entries override earlier ones)
  - paths: default              # where logs live (conf/paths)
  - hydra: default              # run directory layout (conf/hydra)
  - data: null                  # null: the checkpoint's data config; data=<conf/data name> replaces it
  - suite: full                 # EvalSuite arguments: every metric on every subset (conf/suite)
  - _self_

task_name: eval                 # first level of the run directory
ckpt_path: ???                  # the checkpoint to evaluate (required)
name: eval                      # names the run directory (with the seed)
seed: 0                         # seed_everything before evaluation
run_name: ${name}_seed${seed}   # run directory name (deterministic)
split: test                     # the split to evaluate: test, val, or train (underfitting vs poor generalisation)
planner: null                   # null: the checkpoint's planner; a conf/model/planner name swaps it in (e.g. const_vel)
allow_untrained_planner: false  # true: run a learnt planner the checkpoint did not train (perception checkpoint,
                                # or planner=<other learnt planner>); false: refuse it (rule-based ones always run)
batch_size: null                # samples per batch (null: the data config's)
num_workers: null               # DataLoader worker processes (null: the data config's)
overrides: {}                   # keys merged over the run config (after data), e.g. +overrides.metric.ego_width=2
device: cpu                     # torch device of the evaluation (cpu, cuda, cuda:1)
limit_batches: null             # evaluate only the first N batches (null: the whole split)
progress: true                  # rich progress bar over batches
perturbation:                   # test-time navigation-path error (ntt.evaluation.nav_perturb.NavPerturbation)
  lateral_m: 0.0                # lateral bias (m), side drawn per sample
  longitudinal_m: 0.0           # shift along the path (m)
  drop_points: 0                # interior path points replaced by interpolation
  wrong_turn: false             # mirror the route's first turn (or add one)
  exit_swap: false              # decision samples: the path through another exit of the junction ahead
  seed: 0                       # seeds the per-sample choices
