"""Input-stream stamp order (StampOrder) and encoder jumps (PassiveOdometry), issue 9."""

from __future__ import annotations

import math

import pytest

from omni_kinematics.geometry import RobotParams
from omni_kinematics.odometry import PassiveOdometry
from omni_runtime.node import StampOrder


def test_stamps_newer_stale_and_a_jump_back() -> None:
    order = StampOrder(jump=1.0)
    assert [order.check(t) for t in (1.0, 1.01, 1.01, 1.005, 0.5, 1.02)] == [
        "next", "next", "stale", "stale", "stale", "next"]
    # one bogus far-future stamp: the genuine stream is refused until it is a jump back
    assert order.check(1e6) == "next"
    assert order.check(1.03) == "jumped"
    assert order.check(1.04) == "next"
    assert order.check(0.0) == "jumped"  # a restarted simulator


def test_an_encoder_jump_relatches_without_moving() -> None:
    odo = PassiveOdometry(RobotParams())
    odo.update((0.0, 0.0, 0.0))
    x0 = odo.update((0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="re-latched"):
        odo.update((1e308, -1e308, 0.1))
    with pytest.raises(ValueError, match="re-latched"):  # back to the genuine readings
        odo.update((0.1, 0.1, 0.1))
    assert odo.update((0.1, 0.1, 0.1)) == x0
    assert all(math.isfinite(v) for v in odo.update((0.2, 0.2, 0.2)))
