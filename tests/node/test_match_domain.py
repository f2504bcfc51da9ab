"""omni-match refuses a domain where another match runs (omni_bringup.match.match_on_domain).

The harness's node stands in for the other match: it publishes the simulator's ``/clock`` and a
robot's ``motor_voltages``, as a running match's processes do.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import Twist
from omni_msgs.msg import MotorVoltages
from rosgraph_msgs.msg import Clock as ClockMsg

from omni_bringup import match
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]


def test_a_domain_where_a_match_publishes_is_refused_before_any_process_starts(
        ros: RosHarness, tmp_path: Path) -> None:
    ros.publisher(ClockMsg, "/clock")
    ros.publisher(MotorVoltages, "/cyan/r1/motor_voltages")

    with pytest.raises(RuntimeError) as err:
        match.observer_node(ros.domain_id)
    text = str(err.value)
    assert f"domain {ros.domain_id} is in use by another match" in text
    assert "/clock (/test_harness)" in text and "/cyan/r1/motor_voltages (/test_harness)" in text

    # the command line: a one-line error, exit 1, and nothing started or written
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "omni_bringup.match", "--duration", "2", "--domain-id",
         str(ros.domain_id), "--out", str(out)],
        cwd=ROOT, env=ros.env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert f"match failed: domain {ros.domain_id} is in use by another match" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists() or not any(out.iterdir())
    assert ros.io.count_subscribers("/cyan/r1/motor_voltages") == 0  # no simulator joined

    # a second node that watches the match there (a bench's) joins it on request
    context, node, _executor = match.observer_node(ros.domain_id, "watcher", alone=False)
    try:
        assert node.get_name() == "watcher"
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_a_domain_is_in_use_while_a_participant_of_it_lives() -> None:
    first = RosHarness()
    assert match.domain_in_use(first.domain_id) is True  # the harness's own participant
    second = RosHarness()  # the next domain of this worker's: its ports are 250 further on
    try:
        first.close()
        assert match.domain_in_use(first.domain_id) is False
        assert match.domain_in_use(second.domain_id) is True
    finally:
        second.close()
    assert match.domain_in_use(second.domain_id) is False


def test_nodes_that_publish_no_match_topic_leave_the_domain_free(ros: RosHarness) -> None:
    ros.publisher(Twist, "/cmd_vel")  # a teleop, say
    ros.subscribe(ClockMsg, "/clock")  # a viewer reads the match's topics: that is fine
    ros.wait_for_publishers("/cmd_vel")

    assert match.match_on_domain(ros.io, wait=0.5) == []
    context, node, _executor = match.observer_node(ros.domain_id)
    try:
        assert node.get_name() == "match_observer"
        # and the runner's own publishers are not another match
        node.create_publisher(ClockMsg, "/clock", 1)
        assert match.match_on_domain(node, wait=0.3) == []
    finally:
        node.destroy_node()
        context.try_shutdown()
