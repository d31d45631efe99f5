# L_target: cross-entropy between the candidate probabilities and a soft label around the GT 3 s end
# point (mode soft, sigma 1 m); the paper's (NTT_METHOD.md section 4) is mode bce: BCE against the
# one-hot label of the nearest candidate. Quickstart, one seed: val target miss 44.5 -> 35.5 %,
# test 38.8 -> 32.8 % (docs/benchmarks.md).
target:                         # term name
  _target_: ntt.losses.target_loss.TargetLoss  # the class
  weight: 1.0                   # term weight inside the group (the stage's w_t scales the group)
  mode: soft                    # soft (cross-entropy, Gaussian label around the end point) | bce (paper) | nll (DenseTNT)
  eps: 1.0e-6                   # probability clamp of log(1 - p)
  sigma: 1.0                    # width (m) of the soft label (mode soft)
