"""Rotations at the boundary: bounded per cycle against the turn the robot reports it applied (RSol
A, B, C, across KUKA's +-180 deg wrap), and a reported turn beyond the limits rejected."""

import pytest

from rthshil.model.period import DEFAULT_PERIOD
from rthshil.protocol.codec import RobMessage
from rthshil.rsi.limits import LimitGuard
from rthshil.rsi.settings import Limits


def rob(c_sol: float, ipoc: int = 1) -> RobMessage:
    return RobMessage(ipoc, "KUKA", {"RIst": (1200.0, 0.0, 900.0, 0.0, 0.0, 179.9),
                                     "RSol": (1200.0, 0.0, 900.0, 0.0, 0.0, c_sol)})


def test_a_turn_across_the_wrap_is_the_small_turn_and_bounds_the_next_step():
    guard = LimitGuard(Limits(), "cartesian", DEFAULT_PERIOD)
    guard.start(rob(179.9))
    assert guard.plausible(rob(-179.95, 2), 1) is None  # 0.15 deg past +180, not -359.85
    assert guard.applied[5] == pytest.approx(0.15)
    out, clipped, nonfinite = guard.bound((0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (0.0,) * 6)
    assert clipped and not nonfinite and out[5] == pytest.approx(0.15 + 0.05)  # one step from what it applied


def test_a_reported_turn_beyond_the_limits_is_rejected():
    guard = LimitGuard(Limits(), "cartesian", DEFAULT_PERIOD)
    guard.start(rob(179.9))
    assert guard.plausible(rob(179.9 - 20.0, 2), 1) == "implausible_correction"  # 20 deg: beyond 5 + 0.05
