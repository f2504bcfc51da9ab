"""OmniNode's rejections: every one counted, at most one logged per REJECT_LOG_PERIOD."""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from omni_runtime import qos
from omni_runtime.node import OmniNode
from omni_runtime.testing import RosHarness


class _Rejecter(OmniNode):
    REJECT_LOG_PERIOD = 0.3


def test_rejections_are_all_counted_and_their_log_throttled(
        ros: RosHarness, capfd: pytest.CaptureFixture[str]) -> None:
    node = ros.add_node(_Rejecter, "rejecter")
    for i in range(40):
        node.reject("a NaN" if i % 2 else "out of range")
    assert node.rejections == {"a NaN": 20, "out of range": 20}
    first = capfd.readouterr().err
    assert first.count("rejected input:") == 1, first
    assert "rejected input: out of range" in first  # the first one is logged
    time.sleep(0.35)  # a period later the next rejection is logged again, once
    for _ in range(5):
        node.reject("a NaN")
    second = capfd.readouterr().err
    assert second.count("rejected input: a NaN") == 1, second
    assert node.rejections["a NaN"] == 25


def test_diagnostics_are_built_only_for_a_reader(ros: RosHarness) -> None:
    """Nobody reads /diagnostics in an unrecorded match: publish_diagnostics then builds
    nothing; once a subscription is there, it publishes the node's status with its counts."""
    node = ros.add_node(_Rejecter, "diagnosed")
    node.reject("a NaN")
    built: list[DiagnosticArray] = []
    original = node._diag_pub.publish

    def publish(msg: DiagnosticArray) -> None:  # the real publish, counted
        built.append(msg)
        original(msg)

    node._diag_pub.publish = publish
    ros.spin_for(1.3)  # its timer ran at least once, with nobody reading
    assert node._diag_pub.get_subscription_count() == 0
    node.publish_diagnostics()
    assert built == []
    inbox = ros.subscribe(DiagnosticArray, "/diagnostics", qos.STATE)
    ros.wait_for_subscribers(node._diag_pub)
    ros.spin_until(lambda: any(s.name == node.get_fully_qualified_name()
                               for m in inbox.messages for s in m.status),
                   what="the node's status on /diagnostics")
    status = next(s for m in inbox.messages for s in m.status
                  if s.name == node.get_fully_qualified_name())
    assert {kv.key: kv.value for kv in status.values}["rejected: a NaN"] == "1"
    assert built
