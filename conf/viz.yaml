# ntt-viz: evaluation pictures of a checkpoint (BEV like the paper's Figure 4, two planners side by
# side, the worst samples by L2 and by collision) on a split, with the data config saved in it.
#   ntt-viz ckpt_path=logs/train/quickstart_seed0/checkpoints/last.ckpt
#   ntt-viz ckpt_path=A.ckpt compare_ckpt=B.ckpt split=val num_samples=4
#   ntt-viz ckpt_path=A.ckpt compare_planner=const_vel     # the same checkpoint, another planner
#   ntt-viz ckpt_path=... data=scenarionet data.dir=<pkl folder>   # another data set (conf/data group)
defaults:                       # composition order (later entries override earlier ones)
  - paths: default              # where logs live (conf/paths)
  - hydra: default              # run directory layout (conf/hydra)
  - data: null                  # null: the first checkpoint's data config; data=<conf/data name> replaces it
  - _self_

task_name: viz                  # first level of the run directory
ckpt_path: ???                  # the checkpoint to draw (required)
planner: null                   # null: its trained planner; a conf/model/planner name replaces it (const_vel ...)
compare_ckpt: null              # a second checkpoint: side_by_side_<idx>.png of the same samples
compare_planner: null           # planner of the second model (null: its own); alone, compares ckpt_path with it
allow_untrained_planner: false  # true: draw a learnt planner the checkpoint did not train (as in ntt-eval)
names: null                     # [name A, name B] of the two models in the pictures (null: planner + run dir)
name: viz                       # names the run directory (with the seed)
seed: 0                         # seed_everything before the pictures
run_name: ${name}_seed${seed}   # run directory name (deterministic)
split: test                     # the split to draw: test or val
overrides: {}                   # keys merged over the saved run config, e.g. {data: {batch_size: 2}}
device: auto                    # auto (cuda if available, else cpu), cpu, cuda, cuda:1 ...
max_batches: null               # score only the first N batches of the split (null: all)
num_samples: 8                  # sample_<idx>.png for the first N scored samples
turning_first: true             # ... taking the turning ones first (the flag is a LEAK from the GT future:
                                # used to pick pictures only)
worst_k: 9                      # samples of the worst_l2.png / worst_collision.png grids (3 columns)
out_dir: ${paths.output_dir}    # where the PNGs (and scores.csv, the per-sample scores) go
figure:                         # drawing options (ntt.viz.layers.draw_plan_figure)
  score: 0.5                    # class-probability threshold of the decoded map elements and agents drawn
  top_k: 10                     # likeliest target candidates shaded by probability
  num_modes: 3                  # likeliest motion modes drawn per detected agent
  map_source: both              # gt, pred or both (GT wide and faint, decoded thin)
dpi: 100                        # PNG resolution (dots per inch)
wandb: false                    # also log the PNGs to a wandb run (lazy import)
wandb_project: ntt              # wandb project
wandb_mode: ${oc.env:WANDB_MODE,offline}  # offline unless WANDB_MODE says otherwise (online | disabled)
