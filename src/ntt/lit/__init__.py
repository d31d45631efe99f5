"""Training framework: the LightningModule of both stages, the objective, the optimizer, checkpoint
and logging plumbing (driven by the Hydra configs in ``conf/``)."""

from ntt.lit.module import NTTLitModule
from ntt.lit.objective import Objective
from ntt.lit.optim import OptimConfig, build_optimizer

__all__ = ["NTTLitModule", "Objective", "OptimConfig", "build_optimizer"]
