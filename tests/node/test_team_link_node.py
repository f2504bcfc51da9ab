"""The team-link node over Fast DDS: a local domain and a radio domain, signed both ways.

The test plays the other end of the radio itself (a second harness on the radio domain, with
its own Signer and Verifier under the same key file).
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from omni_msgs.msg import (
    LocalWorld,
    Role,
    RoleAssignment,
    RoleAssignmentEntry,
    SignedEnvelope,
    TeamWorldModel,
)
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message

from omni_runtime import qos
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness
from team_link.core import Signer, Verifier, generate_key, load_key, write_key
from team_link.node import TeamLinkNode, envelope_from_msg, envelope_msg
from team_link.radio import ENVELOPE, PLAIN, RADIO, radio_topics, read_frame, write_frame

pytestmark = pytest.mark.dds

ROOT = Path(__file__).resolve().parents[2]
DOWN, UP = radio_topics("cyan")
#: s: what waits on the radio waits for the link's radio half, a process of its own, to start
#: and be discovered (slow on a loaded 2-core machine); a guard, not a measure
RADIO_START = 40.0


@pytest.fixture
def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "cyan.key"
    write_key(path, generate_key())
    return path


@pytest.fixture
def radio() -> Iterator[RosHarness]:
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


def link(ros: Any, radio: RosHarness, key_file: Path, ns: str = "/cyan/r1",
         **params: Any) -> TeamLinkNode:
    node: TeamLinkNode = ros.add_node(TeamLinkNode, "team_link", namespace=ns,
                                      parameter_overrides={
                                          "key_file": str(key_file),
                                          "radio_domain": radio.domain_id,
                                          "radio_discovery": "LOCALHOST", **params})
    return node


def spin_both(ros: Any, radio: RosHarness, cond: Callable[[], bool], what: str,
              timeout: float = RADIO_START, status: Callable[[], str] | None = None) -> None:
    def check() -> bool:
        radio.spin_once(0.005)
        return cond()
    ros.spin_until(check, timeout=timeout, what=what, status=status)


def assignment(role: int, robot: str = "r1", sequence: int = 7) -> RoleAssignment:
    return RoleAssignment(team="cyan", sequence=sequence, assignments=[
        RoleAssignmentEntry(robot=robot, role=Role(id=role))])


def test_verified_envelopes_reach_localhost_and_the_rest_is_counted(
        ros: Any, radio: RosHarness, key_file: Path) -> None:
    node = link(ros, radio, key_file)
    key = load_key(key_file)
    ground = Signer(key, "cyan/ground")
    down = radio.publisher(SignedEnvelope, DOWN, RADIO)
    plain = radio.publisher(RoleAssignment, "/cyan/role_assignment", qos.LATCHED)
    roles = ros.subscribe(RoleAssignment, "/cyan/role_assignment", qos.LATCHED)
    diags = ros.subscribe(DiagnosticArray, "/diagnostics", qos.STATE)
    spin_both(ros, radio, lambda: down.get_subscription_count() >= 1
              and plain.get_subscription_count() >= 1, "the link on the radio")

    def seal(msg: RoleAssignment, signer: Signer = ground) -> Any:
        return signer.seal("/cyan/role_assignment", "omni_msgs/msg/RoleAssignment",
                           serialize_message(msg))

    good = seal(assignment(Role.ATTACKER))

    def through() -> bool:  # until the link's reader has matched the test's writer
        down.publish(envelope_msg(seal(assignment(Role.ATTACKER))))
        radio.spin_once(0.05)
        return bool(roles.messages)
    ros.spin_until(through, what="a signed role assignment on the robot's localhost",
                   timeout=RADIO_START)
    forged = envelope_msg(seal(assignment(Role.GOAL_KEEPER)))
    forged.payload[-1] ^= 1
    untagged = envelope_msg(seal(assignment(Role.DEFENDER)))
    untagged.tag = []
    stranger = envelope_msg(seal(assignment(Role.GOAL_KEEPER), Signer(generate_key(),
                                                                     "cyan/ground")))
    robot_signed = envelope_msg(seal(assignment(Role.GOAL_KEEPER), Signer(key, "cyan/r2")))
    for msg in (envelope_msg(good), forged, untagged, stranger, robot_signed,
                envelope_msg(good)):  # the last one: a replay
        down.publish(msg)
    plain.publish(assignment(Role.GOAL_KEEPER))

    def counted() -> bool:
        return all(node.rejections[r] >= 1 for r in (
            "forged", "untagged", "wrong key", "replayed",
            "unexpected sender 'cyan/r2' for /cyan/role_assignment",
            "untagged: plain omni_msgs/msg/RoleAssignment on the radio"))
    spin_both(ros, radio, counted, "every rejection counted",
              status=lambda: f"{dict(node.rejections)}, {node.verifier.counts}")
    ros.spin_for(0.3)
    # the repeats of the same assignment went out once; nothing else got through
    assert [[e.role.id for e in m.assignments] for m in roles.messages] == [[Role.ATTACKER]]
    assert node.verifier.counts["accepted"] >= 2 and node.verifier.accepted.keys() == {
        "cyan/ground"}
    status = diags.wait(lambda m: any(s.name == "/cyan/r1/team_link" and any(
        kv.key == "rejected: forged" for kv in s.values) for s in m.status),
        what="the link's counters on /diagnostics")
    values = {kv.key: kv.value for kv in status.status[0].values}
    assert int(values["accepted"]) >= 2 and values["side"] == "robot"


def test_local_topics_go_out_signed(ros: Any, radio: RosHarness, key_file: Path) -> None:
    link(ros, radio, key_file)
    verifier = Verifier(load_key(key_file))
    up = radio.subscribe(SignedEnvelope, UP, RADIO)
    world = ros.publisher(LocalWorld, "/cyan/r1/local_world", qos.STATE)
    ros.wait_for_subscribers(world)
    sent = LocalWorld(team="cyan", robot="r1", pose_confidence=0.5)
    sent.header.stamp.sec = 12
    sent.header.frame_id = "field"
    sent.pose.pose.position.x = 1.25
    sent.pose.pose.orientation.w = 1.0

    def arrived() -> bool:
        world.publish(sent)
        radio.spin_once(0.05)
        return bool(up.messages)
    ros.spin_until(arrived, what="an uplink envelope",
                   timeout=RADIO_START)
    env = envelope_from_msg(up.messages[0])
    assert (env.topic, env.sender) == ("/cyan/r1/local_world", "cyan/r1")
    assert verifier.verify(env) is None
    got = deserialize_message(env.payload, LocalWorld)
    assert got.pose.pose.position.x == 1.25 and got.header.stamp.sec == 12


def test_impairment_set_at_run_time_loses_and_holds_envelopes(
        ros: Any, radio: RosHarness, key_file: Path) -> None:
    node = link(ros, radio, key_file)
    up = radio.subscribe(SignedEnvelope, UP, RADIO)
    world = ros.publisher(LocalWorld, "/cyan/r1/local_world", qos.STATE)
    ros.wait_for_subscribers(world)
    result = node.set_parameters([Parameter("impair.loss", value=1.0)])
    assert result[0].successful, result[0].reason

    def lost() -> bool:
        world.publish(LocalWorld(team="cyan", robot="r1"))
        radio.spin_once(0.05)
        return node.lost >= 5
    ros.spin_until(lost, what="five envelopes lost",
                   timeout=RADIO_START)
    radio.spin_for(0.2)
    assert not up.messages
    gone = node.lost
    node.set_parameters([Parameter("impair.loss", value=0.0),
                         Parameter("impair.delay", value=0.3)])
    ros.spin_for(0.1)

    def arrived() -> bool:
        world.publish(LocalWorld(team="cyan", robot="r1"))
        radio.spin_once(0.05)
        return bool(up.messages)
    ros.spin_until(arrived, what="a delayed uplink envelope",
                   timeout=RADIO_START)
    assert node.lost == gone and node.sent > gone


def test_robot_plays_on_its_own_view_when_the_radio_is_silent(
        ros: Any, radio: RosHarness, key_file: Path) -> None:
    node = link(ros, radio, key_file, own_view_after=0.3)
    world = ros.publisher(LocalWorld, "/cyan/r1/local_world", qos.STATE)
    models = ros.subscribe(TeamWorldModel, "/cyan/team_world_model", qos.STATE)
    ros.wait_for_subscribers(world)
    ros.spin_for(0.4)
    for k in range(1, 6):
        msg = LocalWorld(team="cyan", robot="r1", pose_confidence=0.9)
        msg.header.stamp.sec = k
        msg.header.frame_id = "field"
        msg.pose.pose.position.x = 2.0
        msg.pose.pose.orientation.w = 1.0
        msg.pose.covariance = [0.01 if i in (0, 7, 35) else 0.0 for i in range(36)]
        world.publish(msg)
    got = models.wait(lambda m: any(r.name == "r1" and r.active for r in m.robots),
                      what="an own-view team world model")
    assert got.team == "cyan" and got.robots[0].x == pytest.approx(2.0)
    assert node.own_views >= 1


def test_ground_side_takes_each_robots_uplink(ros: Any, radio: RosHarness,
                                              key_file: Path) -> None:
    node = link(ros, radio, key_file, ns="/cyan", robots=["r1", "r2"])
    key = load_key(key_file)
    up = radio.publisher(SignedEnvelope, UP, RADIO)
    worlds = ros.subscribe(LocalWorld, "/cyan/r2/local_world", qos.STATE)
    spin_both(ros, radio, lambda: up.get_subscription_count() >= 1, "the ground link")
    payload = serialize_message(LocalWorld(team="cyan", robot="r2"))
    spoofer = Signer(key, "cyan/r1")  # a team member signing for another robot
    robot = Signer(key, "cyan/r2")

    def through() -> bool:
        up.publish(envelope_msg(spoofer.seal("/cyan/r2/local_world",
                                             "omni_msgs/msg/LocalWorld", payload)))
        up.publish(envelope_msg(robot.seal("/cyan/r2/local_world", "omni_msgs/msg/LocalWorld",
                                           payload)))
        radio.spin_once(0.05)
        return bool(worlds.messages) and node.rejections[
            "unexpected sender 'cyan/r1' for /cyan/r2/local_world"] >= 1
    ros.spin_until(through, what="r2's local world on the ground and the spoof counted",
                   timeout=RADIO_START)
    assert worlds.messages[0].robot == "r2"
    assert node.verifier.accepted.keys() == {"cyan/r2"}


def test_same_domain_for_both_sides_is_refused(ros: Any, key_file: Path) -> None:
    with pytest.raises(ParameterError, match=r"radio_domain.*local domain"):
        ros.add_node(TeamLinkNode, "team_link", namespace="/cyan/r1", parameter_overrides={
            "key_file": str(key_file), "radio_domain": ros.domain_id})


@pytest.mark.parametrize(("mode", "content", "match"), [
    (0o644, "ab" * 32, "mode 0644"),
    (0o600, "ab" * 8, "holds 8 bytes"),
    (None, "", "No such file"),
])
def test_bad_key_file_stops_the_process_with_exit_code_2(
        ros: Any, tmp_path: Path, mode: int | None, content: str, match: str) -> None:
    path = tmp_path / "team.key"
    if mode is not None:
        path.write_text(content)
        os.chmod(path, mode)
    proc = subprocess.run(
        [sys.executable, "-m", "omni_bringup.node_main", "team_link", "--namespace", "/cyan/r1",
         "--ros-args", "-p", f"key_file:={path}", "-p", f"radio_domain:={ros.domain_id + 1}"],
        env=ros.env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "parameter 'key_file'" in proc.stderr and match in proc.stderr
    assert "Traceback" not in proc.stderr


def test_a_local_side_that_discovers_the_network_is_refused(ros: Any, key_file: Path) -> None:
    env = {**ros.env(), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(var, None)
    proc = subprocess.run(
        [sys.executable, "-m", "omni_bringup.node_main", "team_link", "--namespace", "/cyan/r1",
         "--ros-args", "-p", f"key_file:={key_file}", "-p", f"radio_domain:={ros.domain_id + 1}"],
        env=env, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "must discover only localhost" in proc.stderr and "localhost_only.xml" in proc.stderr


def test_frames_round_trip_and_a_broken_stream_is_refused() -> None:
    buf = io.BytesIO()
    write_frame(buf, ENVELOPE, b"abc")
    write_frame(buf, PLAIN, b"/cyan/game_state")
    buf.seek(0)
    assert read_frame(buf) == (ENVELOPE, b"abc")
    assert read_frame(buf) == (PLAIN, b"/cyan/game_state")
    assert read_frame(buf) is None  # the end of the stream
    assert read_frame(io.BytesIO(b"E\x00\x00\x00\x05ab")) is None  # cut short
    with pytest.raises(ValueError, match="frame of"):
        read_frame(io.BytesIO(b"E\xff\xff\xff\xff"))


def test_a_killed_radio_half_is_restarted(ros: Any, radio: RosHarness, key_file: Path) -> None:
    node = link(ros, radio, key_file)
    up = radio.subscribe(SignedEnvelope, UP, RADIO)
    world = ros.publisher(LocalWorld, "/cyan/r1/local_world", qos.STATE)
    ros.wait_for_subscribers(world)

    def arrived() -> bool:
        world.publish(LocalWorld(team="cyan", robot="r1"))
        radio.spin_once(0.05)
        return bool(up.messages)
    ros.spin_until(arrived, what="an uplink envelope", timeout=RADIO_START)
    first = node._radio.pid
    node._radio.kill()
    ros.spin_until(lambda: node._radio_restarts >= 1, what="the radio half restarted",
                   timeout=RADIO_START)
    assert node._radio.pid != first
    up.messages.clear()
    ros.spin_until(arrived, what="an uplink envelope through the new radio half",
                   timeout=RADIO_START)
