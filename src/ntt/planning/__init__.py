"""Reference planners that need no training (baselines the learned planners are compared with)."""

from ntt.planning.baselines import CONST_VEL, REFERENCE_PLANS, constant_velocity_plan

__all__ = ["CONST_VEL", "REFERENCE_PLANS", "constant_velocity_plan"]
