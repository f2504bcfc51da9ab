"""LeanExecutor serves subscriptions, sim-time timers, services, guard conditions, coroutines and
QoS event handlers."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from omni_runtime import qos
from omni_runtime.executor import LeanExecutor
from omni_runtime.node import sec_to_stamp
from omni_runtime.testing import RosHarness


def test_timer_on_sim_time_follows_clock(ros: RosHarness) -> None:
    node = ros.add_node(Node, "sim_timer",
                        parameter_overrides=[Parameter("use_sim_time", value=True)])
    fired: list[float] = []
    node.create_timer(0.1, lambda: fired.append(node.get_clock().now().nanoseconds * 1e-9))
    clock = ros.publisher(Clock, "/clock", qos.SENSOR)
    ros.wait_for_subscribers(clock)
    ros.spin_for(0.3)
    assert fired == [], "a sim-time timer fired before /clock moved"
    for k in range(1, 11):
        clock.publish(Clock(clock=sec_to_stamp(0.05 * k)))
        ros.spin_for(0.03)
    ros.spin_until(lambda: len(fired) >= 4, timeout=5.0, what="4 timer calls",
                   status=lambda: f"fired at {fired}")
    # 0.5 s of sim time passed: the 0.1 s timer ran about 5 times, each at sim time
    assert 4 <= len(fired) <= 6, fired
    assert all(0.0 < t <= 0.5 + 1e-9 for t in fired), fired


def test_parameter_services_and_coroutine_callbacks(ros: RosHarness) -> None:
    target = ros.add_node(Node, "target")
    target.declare_parameter("gain", 1.0)
    client = AsyncParameterClient(ros.io, "/target")
    ros.spin_until(lambda: client.services_are_ready(), what="parameter services")
    future = client.set_parameters([Parameter("gain", value=2.5)])
    ros.spin_until(future.done, what="set_parameters response")
    assert future.result().results[0].successful
    assert target.get_parameter("gain").value == 2.5

    got: list[str] = []

    async def on_message(msg: String) -> None:  # coroutine callbacks run as tasks
        got.append(msg.data)

    ros.io.create_subscription(String, "/async", on_message, qos.COMMAND)  # type: ignore[arg-type]
    pub = ros.publisher(String, "/async")
    ros.wait_for_subscribers(pub)
    pub.publish(String(data="hello"))
    ros.spin_until(lambda: got == ["hello"], what="the coroutine callback")


@contextlib.contextmanager
def _own_executor(ros: RosHarness, name: str) -> Iterator[tuple[Context, LeanExecutor, Node]]:
    """A second context on the test's domain, with its own LeanExecutor spinning one node
    ``name`` (not the harness's), torn down afterwards."""
    context = Context()
    rclpy.init(context=context, domain_id=ros.domain_id)
    executor = LeanExecutor(context=context)
    node = Node(name, context=context)
    executor.add_node(node)
    try:
        yield context, executor, node
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        context.try_shutdown()


def test_a_service_is_answered_by_an_executor_waiting_without_timeout(ros: RosHarness) -> None:
    """Services join the wait set every _SERVICE_PERIOD only; an executor that waits forever
    (``spin_once(None)``) and that nothing else wakes still answers a request."""
    stop = threading.Event()
    with _own_executor(ros, "idle_target") as (context, executor, target):
        target.declare_parameter("gain", 1.0)

        def spin() -> None:
            while not stop.is_set() and context.ok():
                executor.spin_once(None)

        thread = threading.Thread(target=spin, daemon=True)
        thread.start()
        try:
            client = AsyncParameterClient(ros.io, "/idle_target")
            ros.spin_until(lambda: client.services_are_ready(), what="parameter services")
            for value in (2.0, 3.0):  # the second one after the executor went back to waiting
                future = client.set_parameters([Parameter("gain", value=value)])
                ros.spin_until(future.done, what=f"set_parameters({value}) response")
                assert future.result().results[0].successful
                assert target.get_parameter("gain").value == value
                ros.spin_for(0.3)
        finally:
            stop.set()
            executor.wake()
            thread.join(timeout=5.0)
    assert not thread.is_alive()


def test_a_busy_executor_never_waits_out_the_service_period(ros: RosHarness) -> None:
    """A process woken every 10 ms (a robot's 100 Hz ticks) adds its services on a round that
    comes anyway: none of its waits ends on a timeout for them. The first version bounded every
    wait by the time they fell due, so one round in ten (every _SERVICE_PERIOD) ran nothing."""
    with _own_executor(ros, "busy") as (_context, executor, node):
        node.declare_parameter("gain", 1.0)  # its parameter services are in the executor
        fired: list[float] = []
        node.create_timer(0.01, lambda: fired.append(time.monotonic()))
        for _ in range(5):  # the first rounds: the wait set built, the timer's first call
            executor.spin_once(None)
        empty = 0
        for _ in range(150):  # 1.5 s: fifteen service periods
            before = len(fired)
            executor.spin_once(None)
            empty += len(fired) == before
    # with the old bound about 15 rounds ran nothing; a starved wait may rarely overrun a period
    assert empty <= 3, f"{empty} of 150 rounds ran nothing"


def test_a_round_runs_its_callbacks_in_the_order_the_nodes_were_added(ros: RosHarness) -> None:
    """Eight nodes, each with a subscription to one topic, all ready in the same round: their
    callbacks run in the order the nodes were added (rclpy keeps its nodes in a set, and the
    first version took them in its order: 1 in 40,320 to come out right by chance)."""
    with _own_executor(ros, "first") as (context, executor, first):
        nodes = [first] + [Node(f"n{i}", context=context) for i in range(1, 8)]
        got: list[str] = []
        for node in nodes[1:]:
            executor.add_node(node)
        def callback(name: str) -> Callable[[String], None]:
            return lambda _msg: got.append(name)

        for node in nodes:
            node.create_subscription(String, "/order", callback(node.get_name()), qos.COMMAND)
        pub = ros.publisher(String, "/order")
        ros.wait_for_subscribers(pub, count=8)
        executor.spin_once(0.1)  # the wait set with the eight subscriptions
        pub.publish(String(data="one"))
        time.sleep(0.3)  # delivered to all eight readers before the next round looks
        executor.spin_once(1.0)
        assert got == [n.get_name() for n in nodes]
        for node in nodes[1:]:
            executor.remove_node(node)
            node.destroy_node()


def test_a_callback_that_shuts_the_context_down_ends_the_spin(ros: RosHarness) -> None:
    """The context is checked once a round, after the wait: a callback that shuts it down
    ends the next round with ExternalShutdownException (rclpy's way; later rounds return at
    once), never with an rcl error from waiting on a dead context."""
    with _own_executor(ros, "quitter") as (context, executor, node):
        guard = node.create_guard_condition(context.try_shutdown)
        executor.spin_once(0.05)
        guard.trigger()
        executor.spin_once(0.5)  # the round that runs the callback
        assert not context.ok()
        with pytest.raises(ExternalShutdownException):
            executor.spin_once(0.5)
        executor.spin_once(0.5)  # and after that each round returns


def test_guard_condition_and_entities_created_while_spinning(ros: RosHarness) -> None:
    calls: list[int] = []
    guard = ros.io.create_guard_condition(lambda: calls.append(1))
    ros.spin_for(0.05)
    guard.trigger()
    ros.spin_until(lambda: calls == [1], what="the guard condition callback")
    # a subscription created after spinning started is picked up (wait set rebuilt)
    got: list[str] = []
    ros.io.create_subscription(String, "/late", lambda m: got.append(m.data),  # type: ignore[attr-defined]
                               qos.COMMAND)
    pub = ros.publisher(String, "/late")
    ros.wait_for_subscribers(pub)
    pub.publish(String(data="x"))
    ros.spin_until(lambda: got == ["x"], what="a message on a late subscription")


def test_qos_event_handlers_are_served(ros: RosHarness) -> None:
    """The event handlers, looked at every _EVENT_PERIOD instead of every round, still fire:
    a best-effort publisher meets a reliable subscription -> incompatible QoS on both sides."""
    seen: list[str] = []
    ros.io.create_subscription(
        String, "/mismatch", lambda m: None, qos.COMMAND,
        event_callbacks=SubscriptionEventCallbacks(
            incompatible_qos=lambda info: seen.append("subscription")))
    ros.io.create_publisher(
        String, "/mismatch", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
        event_callbacks=PublisherEventCallbacks(
            incompatible_qos=lambda info: seen.append("publisher")))
    ros.spin_until(lambda: sorted(set(seen)) == ["publisher", "subscription"],
                   what="both incompatible-QoS callbacks", status=lambda: f"seen {seen}")


def test_a_polled_subscription_rides_on_other_rounds_and_still_wakes_a_quiet_process(
        ros: RosHarness) -> None:
    node = ros.add_node(Node, "poller")
    got: list[tuple[str, bool]] = []  # (message, was the subscription in the round's wait set)

    def on_message(msg: String) -> None:
        got.append((msg.data, ros.executor._polls_waited))

    sub = node.create_subscription(String, "/polled", on_message, QoSProfile(depth=100))
    sub.polled = True  # type: ignore[attr-defined]  # as OmniNode.create_subscription(polled=True)
    pub = ros.publisher(String, "/polled", QoSProfile(depth=100))
    ros.wait_for_subscribers(pub)
    # a quiet process (no round for longer than _POLL_QUIET): each message wakes it, the
    # subscription being in the wait set again
    for k in range(3):
        time.sleep(0.1)
        pub.publish(String(data=f"quiet {k}"))
        for _ in range(5):  # a round or two before it arrives, each waiting up to 2 s
            if len(got) == k + 1:
                break
            ros.executor.spin_once(timeout_sec=2.0)
    assert got == [(f"quiet {k}", True) for k in range(3)], got
    # a wait that times out is no round for them: from _POLL_QUIET after the last woken round
    # an idle process waits on them, round after round, instead of waking to look
    time.sleep(0.06)
    for _ in range(3):
        ros.executor.spin_once(timeout_sec=0.02)
        assert ros.executor._polls_waited
    # a busy one (a 5 ms timer): the messages are taken in its rounds, in order, none lost
    ticks: list[int] = []
    node.create_timer(0.005, lambda: ticks.append(1))
    ros.spin_for(0.2)
    for k in range(20):
        pub.publish(String(data=f"busy {k}"))
        ros.spin_for(0.01)
    ros.spin_until(lambda: len(got) == 23, timeout=5.0, what="the busy messages")
    busy = got[3:]
    assert [m for m, _ in busy] == [f"busy {k}" for k in range(20)]
    assert sum(not waited for _, waited in busy) >= 15, busy  # taken without waking for them
