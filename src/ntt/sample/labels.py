"""Command and turning flag of a sample.

**LEAK: both are derived from the ground-truth future** (the ego's next 3 s), at test time too,
as in VAD / ST-P3 / UniAD. They are labels for command-based baselines and for selecting the
turning subset, never a realistic input (the navigation path is; see :mod:`ntt.sample.navigation`).
"""

from __future__ import annotations

import numpy as np

from ntt.vocabulary import LEFT, RIGHT, STRAIGHT

LATERAL_THRESHOLD = 2.0  # m, the protocol's +-2 m rule (paper section 7)


def command_from_future(ego_future: np.ndarray, threshold: float = LATERAL_THRESHOLD) -> int:
    """LEAK (from the GT future). ego_future (6, >=2) in the ego frame (y left): LEFT when the
    lateral offset at 3 s is >= threshold, RIGHT when <= -threshold, else STRAIGHT."""
    y = float(ego_future[-1, 1])
    if y >= threshold:
        return LEFT
    if y <= -threshold:
        return RIGHT
    return STRAIGHT


def turning_from_future(ego_future: np.ndarray, threshold: float = LATERAL_THRESHOLD) -> bool:
    """LEAK (from the GT future). True when max |lateral| over the future (6, >=2) exceeds
    ``threshold`` m (strictly), i.e. the sample belongs to the turning subset."""
    return bool(np.abs(ego_future[:, 1]).max() > threshold)
