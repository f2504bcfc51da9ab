"""Kicker node through the harness: request, kicker state and pose in; KICK out on the right
head only when it is charged and the robot aimed; garbage refused and counted."""

from __future__ import annotations

import math
from typing import Any

import pytest
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from omni_msgs.msg import KickerCommand, KickerHead, KickerState, KickRequest, LocalWorld
from rclpy.parameter import Parameter
from std_msgs.msg import UInt32

from omni_kicker.node import KickerNode
from omni_runtime import qos
from omni_runtime.convert import quaternion_to_yaw, yaw_to_quaternion
from omni_runtime.node import sec_to_stamp
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness

NS = "/cyan/r1"
ANGLES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)


def _pose(t: float, x: float, y: float, theta: float, frame: str = "field"
          ) -> PoseWithCovarianceStamped:
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(theta)
    return msg


def _state(t: float, ball: int | None = None, charged: tuple[bool, ...] = (True,) * 3,
           kicks: int = 0, handler: tuple[bool, ...] = (False,) * 3) -> KickerState:
    msg = KickerState(kicks=kicks, ball_head=KickerState.NO_HEAD)
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "cyan/r1/base_link"
    msg.heads = [KickerHead(angle=ANGLES[i], charged=charged[i], charge=1.0 if charged[i] else 0.3,
                            ball_present=ball == i, handler_on=handler[i]) for i in range(3)]
    return msg


def _request(rid: int, direction: float, power: float, mode: int = KickRequest.KICK,
             frame: str = "field") -> KickRequest:
    msg = KickRequest(request_id=rid, direction=direction, power=power, mode=mode)
    msg.header.frame_id = frame
    return msg


class _Rig:
    def __init__(self, ros: RosHarness, **params: Any) -> None:
        self.ros = ros
        self.node = ros.add_node(KickerNode, "kicker", namespace=NS, parameter_overrides=params)
        self.req = ros.publisher(KickRequest, f"{NS}/kick_request", qos.COMMAND)
        self.state = ros.publisher(KickerState, f"{NS}/kicker_state", qos.STATE)
        self.pose = ros.publisher(PoseWithCovarianceStamped, f"{NS}/pose", qos.SENSOR)
        self.world = ros.publisher(LocalWorld, f"{NS}/local_world", qos.STATE)
        self.cmds = ros.subscribe(KickerCommand, f"{NS}/kicker_command")
        self.aim = ros.subscribe(PoseStamped, f"{NS}/kick_aim", qos.STATE)
        self.status = ros.subscribe(KickerState, f"{NS}/kicker_status", qos.STATE)
        self.failed = ros.subscribe(UInt32, f"{NS}/kick_failed")
        for pub in (self.req, self.state, self.pose, self.world):
            ros.wait_for_subscribers(pub)
        for topic in ("kicker_command", "kick_aim", "kicker_status", "kick_failed"):
            ros.wait_for_publishers(f"{NS}/{topic}")

    def send_state(self, msg: KickerState) -> KickerState:
        """Publish a kicker state and wait until the node relayed it."""
        stamp = msg.header.stamp
        self.state.publish(msg)
        return self.status.wait(lambda m: m.header.stamp == stamp, what="the state relayed")

    def send_pose(self, msg: PoseWithCovarianceStamped) -> None:
        theta = quaternion_to_yaw(msg.pose.pose.orientation)
        self.pose.publish(msg)
        self.ros.spin_until(lambda: self.node.pose is not None
                            and abs(self.node.pose[2] - theta) < 1e-9, what="the pose taken")

    def kicks(self) -> list[KickerCommand]:
        return [c for c in self.cmds.messages if c.action == KickerCommand.KICK]


def test_kick_goes_out_on_the_balls_head_only_when_charged_and_aimed(ros: RosHarness) -> None:
    rig = _Rig(ros)
    rig.send_pose(_pose(1.0, 1.0, 2.0, 0.0))
    rig.send_state(_state(1.0, ball=1, charged=(False, False, False)))
    rig.req.publish(_request(42, math.pi / 2, 0.7))
    # head 1 (120 deg) holds the ball: the robot must face 90 - 120 = -30 deg
    aim = rig.aim.wait(what="the aim for request 42")
    assert aim.header.frame_id == "field"
    assert quaternion_to_yaw(aim.pose.orientation) == _approx(-math.pi / 6)
    assert (aim.pose.position.x, aim.pose.position.y) == (1.0, 2.0)
    ros.spin_for(0.2)
    assert rig.kicks() == [], "fired before aiming"
    # the handler of the head with the ball goes on (automatic), and only that one
    on = rig.cmds.wait(lambda c: c.action == KickerCommand.HANDLER_ON, what="handler on")
    assert on.head == 1
    # aimed, not charged: still nothing
    rig.send_pose(_pose(1.1, 1.0, 2.0, -math.pi / 6 + 0.02))
    rig.send_state(_state(1.1, ball=1, charged=(True, False, True)))
    ros.spin_for(0.2)
    assert rig.kicks() == [], "fired with head 1 uncharged"
    # charged: KICK on head 1 with the power asked, once
    rig.send_state(_state(1.2, ball=1, charged=(True, True, True)))
    kick = rig.cmds.wait(lambda c: c.action == KickerCommand.KICK, what="the kick")
    assert (kick.head, kick.power, kick.request_id) == (1, _approx(0.7), 42)
    assert kick.header.frame_id == "cyan/r1/base_link"
    assert kick.header.stamp == sec_to_stamp(1.2)
    rig.send_state(_state(1.25, ball=1, charged=(True, True, True)))
    # the kicker counts it: served
    done = rig.send_state(_state(1.3, charged=(True, False, True), kicks=1))
    assert done.last_request_id == 42
    assert len(rig.kicks()) == 1
    assert rig.failed.messages == []
    assert sum(rig.node.rejections.values()) == 0


def test_garbage_is_refused_counted_and_never_fires(ros: RosHarness) -> None:
    rig = _Rig(ros)
    rig.send_pose(_pose(1.0, 0.0, 0.0, 0.0))
    rig.send_state(_state(1.0, ball=0))
    node = rig.node
    bad = [_request(1, math.nan, 0.5), _request(2, 0.0, 1.5), _request(3, 0.0, -0.1),
           _request(4, 0.0, math.nan), _request(5, 0.0, 0.5, mode=7), _request(0, 0.0, 0.5),
           _request(6, 0.0, 0.5, frame="cyan/r1/base_link"), _request(8, math.inf, 0.5)]
    for k, msg in enumerate(bad):
        rig.req.publish(msg)
        ros.spin_until(lambda k=k: sum(node.rejections.values()) > k,  # type: ignore[misc]
                       what=f"bad request {k} refused", status=lambda: str(dict(node.rejections)))
    # everyone with an id hears that it failed
    rig.failed.wait_count(7)
    assert sorted(m.data for m in rig.failed.messages) == [1, 2, 3, 4, 5, 6, 8]
    before = sum(node.rejections.values())
    broken = _state(1.1, ball=0)
    broken.ball_head = 7
    nan_charge = _state(1.2, ball=0)
    nan_charge.heads[1].charge = math.nan
    rig.state.publish(broken)
    ros.spin_until(lambda: sum(node.rejections.values()) > before, what="ball_head 7 refused")
    rig.state.publish(nan_charge)
    ros.spin_until(lambda: sum(node.rejections.values()) > before + 1, what="NaN charge refused")
    rig.pose.publish(_pose(1.3, math.nan, 0.0, 0.0))
    ros.spin_until(lambda: sum(node.rejections.values()) > before + 2, what="NaN pose refused")
    rig.pose.publish(_pose(1.4, 0.0, 0.0, 0.0, frame="cyan/r1/odom"))
    ros.spin_until(lambda: sum(node.rejections.values()) > before + 3, what="odom pose refused")
    world = LocalWorld(ball_visible=True)
    world.ball.position.x = math.nan
    rig.world.publish(world)
    ros.spin_until(lambda: sum(node.rejections.values()) > before + 4, what="NaN ball refused")
    assert sum(node.rejections.values()) == len(bad) + 5
    assert rig.kicks() == []
    assert node.pose == (0.0, 0.0, 0.0)
    # a good request still works afterwards: ball at head 0, aimed, charged
    rig.req.publish(_request(9, 0.01, 0.4))
    kick = rig.cmds.wait(lambda c: c.action == KickerCommand.KICK, what="the good kick")
    assert (kick.head, kick.request_id) == (0, 9)


def test_a_request_times_out_or_is_superseded_and_says_so(ros: RosHarness) -> None:
    rig = _Rig(ros, timeout=1.0)
    rig.send_pose(_pose(1.0, 0.0, 0.0, 0.0))
    rig.send_state(_state(1.0))  # no ball anywhere
    rig.req.publish(_request(11, math.pi, 1.0))
    aim = rig.aim.wait(what="the aim for the catch")
    # 180 deg: head 1 (turn +60 deg) or head 2 (-60 deg), the lower index on a tie
    assert abs(quaternion_to_yaw(aim.pose.orientation)) == _approx(math.pi / 3)
    rig.req.publish(_request(12, 0.0, 1.0))  # supersedes 11
    rig.failed.wait(lambda m: m.data == 11, what="11 superseded")
    rig.send_state(_state(1.5))
    assert rig.failed.messages[-1].data == 11
    rig.send_state(_state(2.6))  # 1.1 s without a ball
    rig.failed.wait(lambda m: m.data == 12, what="12 timed out")
    assert rig.kicks() == [] and rig.node.failed == 2


def test_a_cancelled_request_never_fires(ros: RosHarness) -> None:
    """CANCEL ends the open request (it fails, and is reported) without opening another: the
    ball that comes to the head aimed and charged afterwards is not kicked."""
    rig = _Rig(ros)
    rig.send_pose(_pose(1.0, 0.0, 0.0, 0.0))
    rig.send_state(_state(1.0))  # no ball yet
    rig.req.publish(_request(21, 0.0, 1.0))
    rig.aim.wait(what="the aim for request 21")
    rig.req.publish(KickRequest(request_id=22, mode=KickRequest.CANCEL))
    rig.failed.wait(lambda m: m.data == 21, what="21 cancelled")
    rig.send_state(_state(1.1, ball=0))  # the ball at head 0, aimed along 0 rad, charged
    rig.send_state(_state(1.2, ball=0))
    ros.spin_for(0.2)
    assert rig.kicks() == [], "fired a cancelled request"
    assert rig.node.failed == 1 and sum(rig.node.rejections.values()) == 0
    assert [m.data for m in rig.failed.messages] == [21]  # the cancel itself is no request
    # a cancel with nothing open does nothing; a new request works as before
    rig.req.publish(KickRequest(request_id=23, mode=KickRequest.CANCEL))
    rig.req.publish(_request(24, 0.0, 0.5))
    kick = rig.cmds.wait(lambda c: c.action == KickerCommand.KICK, what="the kick of 24")
    assert kick.request_id == 24 and rig.node.failed == 1


def test_the_handler_goes_on_at_the_head_facing_a_near_ball(ros: RosHarness) -> None:
    rig = _Rig(ros)
    rig.send_pose(_pose(1.0, 2.0, 1.0, math.pi / 2))
    world = LocalWorld(ball_visible=True)
    world.header.stamp = sec_to_stamp(1.0)
    # 0.45 m away at body bearing 240 deg (head 2): field bearing 90 + 240 = 330 deg
    bearing = math.pi / 2 + ANGLES[2]
    world.ball.position.x = 2.0 + 0.45 * math.cos(bearing)
    world.ball.position.y = 1.0 + 0.45 * math.sin(bearing)
    rig.world.publish(world)
    ros.spin_for(0.2)
    rig.send_state(_state(1.0))
    on = rig.cmds.wait(lambda c: c.action == KickerCommand.HANDLER_ON, what="handler on")
    assert on.head == 2
    ros.spin_for(0.1)
    assert [c.head for c in rig.cmds.messages if c.action == KickerCommand.HANDLER_ON] == [2]
    # the ball goes far: the handler the kicker reports on goes off
    world.header.stamp = sec_to_stamp(1.1)
    world.ball.position.x, world.ball.position.y = 5.0, 1.0
    rig.world.publish(world)
    ros.spin_for(0.2)
    rig.send_state(_state(1.1, handler=(False, False, True)))
    off = rig.cmds.wait(lambda c: c.action == KickerCommand.HANDLER_OFF, what="handler off")
    assert off.head == 2


def test_the_handler_follows_the_local_world_between_kicker_states(ros: RosHarness) -> None:
    """The sim sends a kicker state only when it changes: a ball coming near shows in the local
    world first, and the handler goes on without a new kicker state."""
    rig = _Rig(ros)
    rig.send_pose(_pose(1.0, 2.0, 1.0, math.pi / 2))
    rig.send_state(_state(1.0))  # no ball seen yet: every handler stays off
    ros.spin_for(0.2)
    assert not [c for c in rig.cmds.messages if c.action == KickerCommand.HANDLER_ON]
    world = LocalWorld(ball_visible=True)
    world.header.stamp = sec_to_stamp(1.05)
    bearing = math.pi / 2 + ANGLES[1]  # 0.45 m away in front of head 1
    world.ball.position.x = 2.0 + 0.45 * math.cos(bearing)
    world.ball.position.y = 1.0 + 0.45 * math.sin(bearing)
    rig.world.publish(world)
    on = rig.cmds.wait(lambda c: c.action == KickerCommand.HANDLER_ON, what="handler on")
    assert on.head == 1


def _approx(x: float) -> Any:
    return pytest.approx(x, abs=1e-6)


def test_parameters_are_checked_alone_and_together(ros: RosHarness) -> None:
    with pytest.raises(ParameterError, match="heads"):
        KickerNode("kicker2", namespace=NS, context=ros.context,
                   parameter_overrides={"heads": 2})
    node = ros.add_node(KickerNode, "kicker", namespace=NS, parameter_overrides={"heads": 1})
    [ok] = node.set_parameters([Parameter("handler.far", value=1.5)])
    assert ok.successful
    [bad] = node.set_parameters([Parameter("handler.near", value=2.0)])  # beyond far
    assert not bad.successful and "handler_far" in bad.reason
    assert node.params["handler.near"] == 0.6
