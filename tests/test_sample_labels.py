"""Command (+-2 m at 3 s) and turning flag (max |lateral| > 2 m): hand-worked, incl. boundaries."""

import numpy as np
import pytest

from ntt.sample.labels import command_from_future, turning_from_future
from ntt.vocabulary import LEFT, RIGHT, STRAIGHT


def future(last_y: float, mid_y: float = 0.0) -> np.ndarray:
    """(6, 3) ego future going forward 5 m per step, lateral ``mid_y`` at step 3, ``last_y`` at 3 s."""
    f = np.zeros((6, 3))
    f[:, 0] = np.arange(1, 7) * 5.0
    f[2, 1], f[5, 1] = mid_y, last_y
    return f


@pytest.mark.parametrize(
    ("last_y", "expected"),
    [
        (2.0, LEFT),
        (5.0, LEFT),
        (1.999, STRAIGHT),
        (0.0, STRAIGHT),
        (-1.999, STRAIGHT),
        (-2.0, RIGHT),
        (-7.0, RIGHT),
    ],
)
def test_command_by_the_2m_rule_at_3s(last_y, expected):
    assert command_from_future(future(last_y)) == expected


def test_command_looks_at_3s_only():
    assert command_from_future(future(0.0, mid_y=4.0)) == STRAIGHT
    assert (RIGHT, LEFT, STRAIGHT) == (0, 1, 2)


@pytest.mark.parametrize(
    ("last_y", "mid_y", "expected"),
    [(2.0, 0.0, False), (2.001, 0.0, True), (-2.001, 0.0, True), (0.0, -2.5, True), (1.0, 1.9, False)],
)
def test_turning_is_strictly_more_than_2m_anywhere_in_the_future(last_y, mid_y, expected):
    assert turning_from_future(future(last_y, mid_y)) is expected
