"""Reference planners that need no training (baselines the learned planners are compared with),
batched polyline ops, and the test-time navigation-path perturbations (:mod:`.nav_perturb`, used by
``ntt-eval`` and ``ntt-sim``)."""

from ntt.planning.baselines import CONST_VEL, REFERENCE_PLANS, constant_velocity_plan

__all__ = ["CONST_VEL", "REFERENCE_PLANS", "constant_velocity_plan"]
