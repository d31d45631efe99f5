# L_target: the paper's (NTT_METHOD.md section 4) BCE against the one-hot label of the candidate
# nearest to the GT 3 s end point (mode bce), chosen by the Optuna search of conf/hparams_search/target
# (docs/results.md: bce, the dense candidates and no teacher forcing in its 3 best of 8 trials);
# mode soft, a cross-entropy against a Gaussian label around the end point, was the earlier default.
target:                         # term name
  _target_: ntt.losses.target_loss.TargetLoss  # the class
  weight: 1.0                   # term weight inside the group (the stage's w_t scales the group)
  mode: bce                     # bce (paper) | soft (cross-entropy, Gaussian label around the end point) | nll (DenseTNT)
  eps: 1.0e-6                   # probability clamp of log(1 - p)
  sigma: 1.0                    # width (m) of the soft label (mode soft)
  offset_weight: 1.0            # smooth-L1 sub-term target_offset (with model.planner.target_offsets)
