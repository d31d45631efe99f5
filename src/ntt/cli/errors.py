"""How the command-line tools end on a user mistake: one line on stderr, exit status 1.

A ``ValueError`` (the type of every check of a config, a checkpoint or a data file:
:class:`~ntt.lit.checkpoint.CheckpointError`, :class:`~ntt.data.errors.DataError`, ...) leaving
the tool becomes ``<tool>: error: <message>`` instead of a traceback; ``HYDRA_FULL_ERROR=1``
keeps the traceback (as for Hydra's own errors).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def user_errors(tool: str) -> Iterator[None]:
    """Turn a ValueError raised inside into ``SystemExit("<tool>: error: <message>")``."""
    try:
        yield
    except ValueError as err:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        raise SystemExit(f"{tool}: error: {err}") from err
