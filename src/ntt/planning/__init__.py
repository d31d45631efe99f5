"""Reference planners that need no training (baselines the learned planners are compared with)."""

from ntt.planning.baselines import constant_velocity_plan

__all__ = ["constant_velocity_plan"]
