# ntt-eval: evaluate a checkpoint with the full evaluation suite (ntt.evaluation.suite.EvalSuite).
#   ntt-eval ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
#   ntt-eval ckpt_path=<perception ckpt> planner=nav_follow        # a rule-based planner on its perception
#   ntt-eval ckpt_path=... perturbation.lateral_m=5                 # a wrong navigation path at test time
defaults:                       # composition order (later entries override earlier ones)
  - paths: default              # where logs live (conf/paths)
  - hydra: default              # run directory layout (conf/hydra)
  - suite: full                 # EvalSuite arguments: every metric on every subset (conf/suite)
  - _self_

task_name: eval                 # first level of the run directory
ckpt_path: ???                  # the checkpoint to evaluate (required)
name: eval                      # names the run directory (with the seed)
seed: 0                         # seed_everything before evaluation
run_name: ${name}_seed${seed}   # run directory name (deterministic)
split: test                     # the split to evaluate: test or val
planner: null                   # null: the checkpoint's planner; a conf/model/planner name swaps it in (e.g. const_vel)
overrides: {}                   # keys merged over the saved run config, e.g. {data: {batch_size: 2, num_workers: 0}}
device: cpu                     # torch device of the evaluation (cpu, cuda, cuda:1)
limit_batches: null             # evaluate only the first N batches (null: the whole split)
progress: true                  # rich progress bar over batches
perturbation:                   # test-time navigation-path error (ntt.evaluation.nav_perturb.NavPerturbation)
  lateral_m: 0.0                # lateral bias (m), side drawn per sample
  longitudinal_m: 0.0           # shift along the path (m)
  drop_points: 0                # interior path points replaced by interpolation
  wrong_turn: false             # mirror the route's first turn (or add one)
  seed: 0                       # seeds the per-sample choices
