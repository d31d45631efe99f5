# @package _global_
# Quickstart, stage 2 (end to end, all modules: w_m 1.0, w_a 0.25, w_t 0.2, w_p 1.0) of the NTT
# planner on the quickstart data set; data, batch and optimiser keys come from stage 1
# (quickstart_perception.yaml). Not a paper row. scripts/quickstart.sh runs both stages:
#   ntt-train experiment=quickstart_perception
#   ntt-train experiment=quickstart init_from=logs/train/quickstart_perception_seed0/checkpoints/last.ckpt
defaults:                       # composition order (later entries override earlier ones)
  - quickstart_perception         # the shared quickstart keys (conf/experiment/quickstart_perception.yaml)
  - override /model/planner: ntt_progress  # NTT + the progress prior, LEAK (conf/model/planner/ntt_progress.yaml)
  - override /stage: e2e          # all loss groups; best checkpoint by val/all/l2_stp3_avg

name: quickstart                  # run dir: logs/train/quickstart_seed<seed>
init_from: null                   # from scratch unless given (the script passes the stage-1 last.ckpt)
model:                          # model keys (conf/model)
  planner:                      # conf/model/planner (ntt_progress.yaml)
    use_ego_status: true          # LEAK switch ON (ego speed, acceleration, yaw rate at t0; "Is Ego Status All
                                  # You Need?"): the same past ego motion the const_vel reference reads. The
                                  # sensor raster is drawn in the t0 ego frame, so without it the model cannot
                                  # see its own speed (val L2 avg 3.5 m after 2 epochs vs 1.4 m with it); its
                                  # MLP is new in stage 2 (init_from lists its keys as missing)
stage:                          # conf/stage/e2e.yaml
  weights:                      # loss-group weights
    target: 0.26                  # w_t (paper 0.2): the best trial of the target search (docs/results.md), rounded
optim:                          # AdamW + warm-up + cosine (OptimConfig)
  lr: 1.5e-3                      # 15x the paper's 1e-4: the best trial of the target search, rounded (stage 1 takes 3e-3)
trainer:                        # lightning Trainer arguments (conf/trainer)
  max_epochs: 6                   # stage-2 epochs
