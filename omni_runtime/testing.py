"""rclpy test harness: an isolated Context and domain per test, spinning in the test's thread.

    def test_odometry(ros):                       # the pytest fixture of tests/conftest.py
        node = ros.add_node(OdometryNode, "odometry", namespace="/cyan/r1")
        pub = ros.publisher(JointState, "/cyan/r1/joint_states")
        inbox = ros.subscribe(Odometry, "/cyan/r1/odom")
        ros.wait_for_subscribers(pub)
        pub.publish(...)
        msg = inbox.wait(lambda m: m.pose.pose.position.x > 0, what="odometry moving forward")

Each harness owns a fresh ``rclpy.Context`` initialised with its own ``ROS_DOMAIN_ID`` (distinct
per pytest-xdist worker and per test) and localhost-only discovery, plus a LeanExecutor. Waiting
spins that executor until the condition holds or the timeout passes, then fails with a message
naming what was awaited and what arrived instead.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import QoSProfile

from omni_runtime import qos
from omni_runtime.executor import LeanExecutor

__all__ = ["Inbox", "RosHarness", "domain_for_test"]

M = TypeVar("M")
N = TypeVar("N", bound=Node)

# Domains 1..100 are split between xdist workers; 0 and 101 stay free for humans and matches.
# OMNI_TEST_DOMAINS="first-last" narrows the range, so that two test sessions on one machine
# (two work trees, say) never share a domain.
_counter = 0


def _domain_range() -> tuple[int, int]:
    spec = os.environ.get("OMNI_TEST_DOMAINS", "")
    if not spec:
        return 1, 100
    try:
        first, last = (int(v) for v in spec.split("-", 1))
    except ValueError:
        raise ValueError(f"OMNI_TEST_DOMAINS={spec!r}: expected 'first-last', "
                         "e.g. '20-39'") from None
    if not 0 <= first <= last <= 101:
        raise ValueError(f"OMNI_TEST_DOMAINS={spec!r}: need 0 <= first <= last <= 101")
    return first, last


def domain_for_test() -> int:
    """A domain id no other test running at the same time uses."""
    global _counter
    first, last = _domain_range()
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    span = max(1, (last - first + 1) // workers)
    _counter += 1
    return first + (index * span) % (last - first + 1) + (_counter % span)


class Inbox(Generic[M]):
    """Messages received on one topic, in order."""

    def __init__(self, harness: RosHarness, topic: str) -> None:
        self.messages: list[M] = []
        self._harness = harness
        self.topic = topic

    def _on(self, msg: M) -> None:
        self.messages.append(msg)

    def wait(
        self,
        predicate: Callable[[M], bool] = lambda _m: True,
        *,
        timeout: float = 10.0,
        what: str = "",
    ) -> M:
        """Spin until a message satisfying ``predicate`` has arrived; return the first such."""
        seen = 0

        def found() -> bool:
            nonlocal seen
            for msg in self.messages[seen:]:
                seen += 1
                if predicate(msg):
                    self._match = msg
                    return True
            return False

        self._harness.spin_until(
            found, timeout=timeout,
            what=what or f"a matching message on {self.topic}",
            status=lambda: f"{len(self.messages)} messages arrived on {self.topic}",
        )
        return self._match

    def wait_count(self, n: int, *, timeout: float = 10.0) -> list[M]:
        """Spin until at least ``n`` messages arrived; return them all."""
        self._harness.spin_until(
            lambda: len(self.messages) >= n, timeout=timeout,
            what=f"{n} messages on {self.topic}",
            status=lambda: f"{len(self.messages)} arrived",
        )
        return self.messages


class RosHarness:
    """One test's ROS world: context, domain, executor, a helper node for pubs and subs."""

    def __init__(self, domain_id: int | None = None) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self.domain_id = domain_for_test() if domain_id is None else domain_id
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = LeanExecutor(context=self.context)
        self.nodes: list[Node] = []
        self.io = Node("test_harness", context=self.context)
        self.executor.add_node(self.io)

    def env(self) -> dict[str, str]:
        """Environment for a subprocess that must join this harness's domain."""
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        return env

    def add_node(self, cls: Callable[..., N], name: str, **kwargs: Any) -> N:
        """Create a node of ``cls`` in this context and spin it with the others."""
        node = cls(name, context=self.context, **kwargs)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove_node(self, node: Node) -> None:
        """Stop spinning ``node`` and destroy it (e.g. to run a second instance)."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def publisher(self, msg_type: type, topic: str, profile: QoSProfile = qos.COMMAND) -> Any:
        return self.io.create_publisher(msg_type, topic, profile)

    def subscribe(self, msg_type: type[M], topic: str,
                  profile: QoSProfile = qos.COMMAND) -> Inbox[M]:
        inbox: Inbox[M] = Inbox(self, topic)
        self.io.create_subscription(msg_type, topic, inbox._on, profile)
        return inbox

    def spin_once(self, timeout: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin_once(min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(
        self,
        condition: Callable[[], bool],
        *,
        timeout: float = 10.0,
        what: str = "the condition",
        status: Callable[[], str] | None = None,
    ) -> None:
        """Spin until ``condition()``; on timeout fail with ``what`` and ``status()``."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                extra = f" ({status()})" if status else ""
                raise AssertionError(f"timed out after {timeout:.1f} s waiting for {what}{extra}")
            self.spin_once(0.02)

    def wait_for_subscribers(self, publisher: Any, count: int = 1, timeout: float = 10.0) -> None:
        self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout=timeout,
                        what=f"{count} subscriber(s) on {publisher.topic_name}")

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 10.0) -> None:
        self.spin_until(lambda: self.io.count_publishers(topic) >= count, timeout=timeout,
                        what=f"{count} publisher(s) on {topic}")

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in [*self.nodes, self.io]:
            node.destroy_node()
        self.context.try_shutdown()
