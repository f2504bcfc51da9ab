"""Matched endpoints (omni_runtime.matching): the processes' reports, and a lockstep start that
waits for them.

The process under test is the launcher's process entry (``python -m omni_runtime --plan``) with
a model bridge for one robot and that robot's control node, as in a match; the test's harness
stands in for the robot's other parts (the encoders' reader) and for a peer.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import yaml
from omni_msgs.msg import EndpointMatches, MotionGoal
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from omni_bringup.stack import robot_stack
from omni_runtime import matching, qos
from omni_runtime.process import NodeSpec
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]
NS = "/cyan/r1"


# -- the core ----------------------------------------------------------------------------------
def _report(source: str, entries: list[tuple[str, bool, int]], nodes: tuple[str, ...] = ("/a",),
            pending: tuple[str, ...] = ()) -> Any:
    return SimpleNamespace(source=source, nodes=list(nodes), pending=list(pending),
                           topics=[t for t, _, _ in entries], publisher=[p for _, p, _ in entries],
                           matched=[m for _, _, m in entries])


def test_unmatched_names_every_endpoint_short_of_the_graph_and_every_pending_node() -> None:
    graph = {("/x", True): 2, ("/x", False): 1, ("/y", False): 1}

    def peers(topic: str, publisher: bool) -> int:
        return graph.get((topic, publisher), 0)

    def live(node: str) -> bool:
        return node in {"/a", "/b"}

    matched = _report("h/1", [("/x", True, 2), ("/x", False, 1), ("/y", False, 1)])
    assert matching.unmatched([matched], peers, live) == []
    short = _report("h/2", [("/x", True, 1), ("/y", False, 0)], nodes=("/b",), pending=("/c",))
    assert matching.unmatched([matched, short], peers, live) == [
        "h/2: /c not settled",
        "h/2: publisher of /x matched with 1 of the 2 subscriptions in the graph",
        "h/2: subscription of /y matched with 0 of the 1 publishers in the graph"]
    # more than the graph shows is as wrong (the caller's view is not settled)
    assert matching.unmatched([_report("h/3", [("/y", False, 2)])], peers, live) == [
        "h/3: subscription of /y matched with 2 of the 1 publishers in the graph"]
    # a process that has gone (none of its nodes in the graph) is not waited for
    gone = _report("h/4", [("/x", True, 0)], nodes=("/gone",), pending=("/gone2",))
    assert matching.unmatched([gone], peers, live) == []
    bad = _report("h/5", [("/x", True, 2)])
    bad.matched = []
    assert matching.unmatched([bad], peers, live) == [
        "h/5: a malformed report (1 topics, 1 kinds, 0 counts)"]


# -- the process -------------------------------------------------------------------------------
def _start(ros: RosHarness, tmp_path: Path, **bridge: Any) -> subprocess.Popen[bytes]:
    control = next(s for s in robot_stack(NS, (0.0, 0.0, 0.0), vision=False)
                   if s.name == "control")
    specs = [NodeSpec("sim_bridge.model_node:ModelBridgeNode", "model_bridge", "", {
        "robots": [NS], "poses": [0.0, 0.0, 0.0], "mode": "lockstep", "rate": 50.0,
        "start_settle": 0.3, **bridge}), control]
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({"nodes": [asdict(s) for s in specs]}))
    log = open(tmp_path / "process.log", "wb")  # noqa: SIM115 (the process owns it)
    return subprocess.Popen([sys.executable, "-m", "omni_runtime", "--plan", str(plan),
                             "--group", "matching"], env=ros.env(), cwd=ROOT, stdout=log,
                            stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=20)


def _entries(msg: EndpointMatches) -> dict[tuple[str, bool], int]:
    return {(t, bool(p)): int(m) for t, p, m in zip(msg.topics, msg.publisher, msg.matched,
                                                      strict=True)}


def test_a_process_reports_its_matches_and_the_bridge_starts_once_all_are(
        ros: RosHarness, tmp_path: Path) -> None:
    reports = ros.subscribe(EndpointMatches, matching.TOPIC, qos.ANNOUNCEMENTS)
    clock = ros.subscribe(ClockMsg, "/clock", qos.SENSOR)
    proc = _start(ros, tmp_path)
    try:
        # no reader of the encoders yet: not connected, so no tick; the report says the
        # control node's motion goal subscription is matched with nothing, the model bridge's
        # motor_voltages subscription with the control node in the same process
        # this process's reports only (a stray stack in the same domain reports the same names)
        ours = f"/{proc.pid}"
        first = reports.wait(lambda m: m.source.endswith(ours) and "/cyan/r1/control" in m.nodes
                             and not m.pending, timeout=60.0, what="a report with both nodes made")
        entries = _entries(first)
        assert entries[(f"{NS}/motor_voltages", False)] == 1
        assert entries[(f"{NS}/motor_voltages", True)] == 1
        assert entries[(f"{NS}/motion_goal", False)] == 0
        assert set(first.nodes) == {"/model_bridge", "/cyan/r1/control"}
        assert not any(t == matching.TOPIC for t in first.topics)
        ros.spin_for(1.0)
        assert not clock.messages, "ticked before every robot was connected"
        joints = ros.subscribe(JointState, f"{NS}/joint_states", qos.SENSOR)
        # the harness's reader: the report counts it, and the lockstep starts
        reports.wait(lambda m: m.source.endswith(ours)
                     and _entries(m).get((f"{NS}/joint_states", True)) == 1,
                     timeout=30.0, what="the encoders' publisher matched with the harness")
        clock.wait(lambda m: True, timeout=30.0, what="tick 0")
        joints.wait(lambda m: True, timeout=30.0, what="the encoders of tick 0")
    finally:
        _stop(proc)
    assert "not every endpoint matched" not in (tmp_path / "process.log").read_text()


def test_a_peer_that_never_matches_holds_the_start_until_the_timeout_which_names_it(
        ros: RosHarness, tmp_path: Path) -> None:
    # a best-effort writer of a topic the control node reads reliably: the two never match
    ros.publisher(MotionGoal, f"{NS}/motion_goal",
                  QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    ros.subscribe(JointState, f"{NS}/joint_states", qos.SENSOR)
    ticks: list[int] = []
    warned: list[int] = []

    def on_clock(_msg: ClockMsg, info: Any) -> None:
        ticks.append(info["source_timestamp"])

    def on_log(msg: Log, info: Any) -> None:
        if "not every endpoint matched" in msg.msg:
            warned.append(info["source_timestamp"])
            assert f"subscription of {NS}/motion_goal matched with 0 of the 1 publishers" \
                in msg.msg, msg.msg

    # two-argument callbacks: rclpy passes the message info (rclpy's stubs know only one)
    ros.io.create_subscription(ClockMsg, "/clock", cast(Any, on_clock), qos.SENSOR)
    ros.io.create_subscription(Log, "/rosout", cast(Any, on_log), qos.LATCHED)
    proc = _start(ros, tmp_path, start_timeout=4.0)
    try:
        ros.spin_until(lambda: bool(ticks), timeout=60.0, what="tick 0")
        ros.spin_for(0.5)
    finally:
        _stop(proc)
    # written by the bridge before tick 0: its writer's clock orders the two
    assert warned, (tmp_path / "process.log").read_text()[-2000:]
    assert warned[0] < ticks[0]


def test_counts_come_later_while_nothing_changes_and_at_once_after_a_change(
        ros: RosHarness) -> None:
    reports = ros.subscribe(EndpointMatches, matching.TOPIC, qos.ANNOUNCEMENTS)
    node = ros.add_node(Node, "reporting")
    reporter = matching.MatchReporter()
    reporter.attach(node)
    reporter.node_made(node)  # counts, a change: the next count a PERIOD later
    first = reports.wait(lambda m: "/reporting" in m.nodes, timeout=10.0, what="the first report")
    assert "/test_harness" not in first.nodes
    intervals = []
    for _ in range(6):
        reporter.update()  # the same count every time
        intervals.append(reporter._interval)
    assert intervals == [1.0, 2.0, 4.0, 8.0, 8.0, 8.0]
    assert matching.MAX_PERIOD == 8.0
    ros.spin_for(1.0)  # the timer's period is 8 s now (rcl: from its next call on)
    assert len(reports.messages) == 1
    # a new endpoint: counted at the next due count, reported, and the interval starts over
    node.create_subscription(JointState, "/new_topic", lambda _m: None, qos.SENSOR)
    reporter.update()
    assert reporter._interval == matching.PERIOD
    second = reports.wait(lambda m: "/new_topic" in m.topics, timeout=10.0,
                          what="the report with the new subscription")
    assert _entries(second)[("/new_topic", False)] == 0
    # a node that says it has not settled: the timer's next firing counts at once; saying it
    # has settled when it had changes nothing (no count brought forward, none held off)
    for _ in range(3):
        reporter.update()
    reporter.set_pending("/reporting", False)
    assert reporter._interval == 4.0
    reporter.set_pending("/reporting", True)
    reports.wait(lambda m: m.pending == ["/reporting"], timeout=5.0 * matching.PERIOD,
                 what="the pending node reported within a period, not after the back-off")
    reporter.close()
