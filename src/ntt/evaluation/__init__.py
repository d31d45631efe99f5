"""Evaluation: the evaluation loop and checkpoint loading, over the metric suite of
:mod:`ntt.metrics.suite`.

Submodules: ``runner`` (the loop), ``loading`` (checkpoints), ``nav_perturb`` / ``robustness``
(navigation-path perturbations), ``tables`` (result tables). Nothing is imported here: ``loading``
pulls in the Lightning module.
"""
