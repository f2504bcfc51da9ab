"""Shared fixtures: ``ros`` gives each test its own rclpy Context and ROS domain."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


@pytest.fixture
def ros() -> Iterator[object]:
    from omni_runtime.testing import RosHarness

    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()
