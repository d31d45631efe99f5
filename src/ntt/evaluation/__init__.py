"""Evaluation: the evaluation loop and checkpoint loading, over the metric suite of
:mod:`ntt.metrics.suite`.

Submodules: ``runner`` (the loop), ``loading`` (checkpoints), ``robustness`` (the sweep over
the navigation-path perturbations of :mod:`ntt.planning.nav_perturb`), ``tables`` (result
tables). Nothing is imported here: ``loading`` pulls in the Lightning module.
"""
