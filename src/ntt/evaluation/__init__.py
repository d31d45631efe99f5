"""Evaluation: the metric suite, the evaluation loop and checkpoint loading.

Submodules: ``suite`` (:class:`EvalSuite`), ``runner`` (the loop), ``loading`` (checkpoints),
``nav_perturb`` / ``robustness`` (navigation-path perturbations), ``tables`` (result tables).
Only the light :class:`EvalSuite` is imported here: ``loading`` pulls in the Lightning module.
"""

from ntt.evaluation.suite import EvalSuite

__all__ = ["EvalSuite"]
