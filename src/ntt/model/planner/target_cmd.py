"""tgt+cmd (Table 3): the target planner with an embedding of the 3-way command instead of the
navigation feature P.

**LEAK**: ``batch['command']`` is computed from the ground-truth future (+-2 m lateral at 3 s),
at test time too; its open-loop numbers are optimistic.
"""

from __future__ import annotations

from typing import Any

from torch import Tensor, nn

from ntt.model.planner.ntt import TargetPlanner
from ntt.vocabulary import COMMANDS


class TargetCmdPlanner(TargetPlanner):
    """P = Embedding(command) (B, D), command (B,) int64 (LEAK), an index into
    :data:`ntt.vocabulary.COMMANDS`. Args as :class:`TargetPlanner`."""

    traceable = False  # intent checks the command values (TargetPlanner.frozen refuses)

    def __init__(self, dim: int = 64, **kwargs: Any):
        super().__init__(dim, **kwargs)
        self.command_embedding = nn.Embedding(len(COMMANDS), dim)

    def intent(self, batch: dict[str, Tensor]) -> Tensor:
        return self.command_embedding(checked_command(batch["command"]))


def checked_command(command: Tensor) -> Tensor:
    """command (B,) int64 (LEAK, from the GT future), checked to index :data:`ntt.vocabulary.COMMANDS`."""
    if command.dim() != 1 or bool(((command < 0) | (command >= len(COMMANDS))).any()):
        raise ValueError(f"command must be (B,) in 0..{len(COMMANDS) - 1}, got {command.tolist()}")
    return command
