"""tgt+cmd (Table 3): the target planner with an embedding of the 3-way command instead of the
navigation feature P.

**LEAK**: ``batch['command']`` is computed from the ground-truth future (+-2 m lateral at 3 s),
at test time too; its open-loop numbers are optimistic.
"""

from __future__ import annotations

from typing import Any

from torch import Tensor, nn

from ntt.model.planner.ntt import TargetPlanner

NUM_COMMANDS = 3  # 0 right, 1 left, 2 straight


class TargetCmdPlanner(TargetPlanner):
    """P = Embedding(command) (B, D), command (B,) int64 in {0, 1, 2} (LEAK). Args as
    :class:`TargetPlanner`."""

    traceable = False  # intent checks the command values (TargetPlanner.frozen refuses)

    def __init__(self, dim: int = 64, **kwargs: Any):
        super().__init__(dim, **kwargs)
        self.command_embedding = nn.Embedding(NUM_COMMANDS, dim)

    def intent(self, batch: dict[str, Tensor]) -> Tensor:
        return self.command_embedding(checked_command(batch["command"]))


def checked_command(command: Tensor) -> Tensor:
    """command (B,) int64 (LEAK, from the GT future), checked to lie in {0, 1, 2}."""
    if command.dim() != 1 or bool(((command < 0) | (command >= NUM_COMMANDS)).any()):
        raise ValueError(f"command must be (B,) in 0..{NUM_COMMANDS - 1}, got {command.tolist()}")
    return command
