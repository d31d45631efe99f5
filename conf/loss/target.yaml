# L_target: BCE between the candidate probabilities and the one-hot label of the candidate
# nearest the GT 3 s end point (NTT_METHOD.md section 4).
target:                         # term name
  _target_: ntt.losses.target_loss.TargetLoss  # the class
  weight: 1.0                   # term weight inside the group (the stage's w_t scales the group)
  mode: bce                     # bce (paper) | nll (DenseTNT) | soft (cross-entropy, Gaussian label around the end point)
  eps: 1.0e-6                   # probability clamp of log(1 - p)
  sigma: 1.0                    # width (m) of the soft label (mode soft)
