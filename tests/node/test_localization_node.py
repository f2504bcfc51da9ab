"""Localization node through the harness: odometry, observations in; pose, TF, local world out."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from omni_msgs.msg import (
    FlagObservation,
    GoalObservation,
    KickerState,
    LocalWorld,
    ObjectObservation,
    VisionObservations,
    WorldObject,
)
from tf2_msgs.msg import TFMessage

from omni_localization.node import LocalizationNode
from omni_localization.sightings import bearing_to, sightings_at
from omni_runtime import qos
from omni_runtime.convert import quaternion_to_yaw, yaw_to_quaternion
from omni_runtime.field import FieldGeometry
from omni_runtime.node import sec_to_stamp
from omni_runtime.testing import Inbox, RosHarness

NS = "/cyan/r1"
F = FieldGeometry()
_FLAG_ENUM = {"FRONT_LEFT": FlagObservation.FRONT_LEFT, "FRONT_RIGHT": FlagObservation.FRONT_RIGHT,
              "BACK_LEFT": FlagObservation.BACK_LEFT, "BACK_RIGHT": FlagObservation.BACK_RIGHT}


def _odom(t: float, x: float = 0.0, y: float = 0.0, th: float = 0.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "cyan/r1/odom"
    msg.child_frame_id = "cyan/r1/base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(th)
    return msg


def _observations(t: float, pose: tuple[float, float, float], *, flags: bool = True,
                  ball: tuple[float, float] | None = None) -> VisionObservations:
    """The ideal observations of ``pose`` (the forward model), as vision publishes them."""
    s = sightings_at(pose, F, flags=flags)
    msg = VisionObservations()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "cyan/r1/base_link"
    for g in s.goals:
        msg.goals.append(GoalObservation(
            goal=GoalObservation.BLUE if g.goal == "blue" else GoalObservation.YELLOW,
            left_bearing=g.left, right_bearing=g.right, centre_bearing=g.centre,
            distance=g.distance or 0.0, has_distance=g.distance is not None, confidence=1.0))
    for f in s.flags:
        msg.flags.append(FlagObservation(flag=_FLAG_ENUM[f.name or ""], bearing=f.bearing,
                                         distance=f.distance or 0.0,
                                         has_distance=f.distance is not None, confidence=1.0))
    if ball is not None:
        msg.objects.append(ObjectObservation(
            kind=ObjectObservation.BALL, bearing=bearing_to(pose, ball),
            distance=math.dist(pose[:2], ball), has_distance=True, confidence=0.8))
    return msg


@dataclass
class Rig:
    """The node under test and the test's ends of its topics."""

    node: LocalizationNode
    odom: Any
    obs: Any
    pose: Inbox[PoseWithCovarianceStamped]
    world: Inbox[LocalWorld]
    tf: Inbox[TFMessage]


def _setup(ros: RosHarness, **params: Any) -> Rig:
    node = ros.add_node(LocalizationNode, "localization", namespace=NS,
                        parameter_overrides=params)
    odom = ros.publisher(Odometry, f"{NS}/odom", qos.SENSOR)
    obs = ros.publisher(VisionObservations, f"{NS}/observations", qos.SENSOR)
    pose = ros.subscribe(PoseWithCovarianceStamped, f"{NS}/pose", qos.SENSOR)
    world = ros.subscribe(LocalWorld, f"{NS}/local_world", qos.STATE)
    tf = ros.subscribe(TFMessage, "/tf", qos.SENSOR)
    ros.wait_for_subscribers(odom)
    ros.wait_for_subscribers(obs)
    ros.wait_for_publishers(f"{NS}/pose")
    ros.wait_for_publishers(f"{NS}/local_world")
    return Rig(node, odom, obs, pose, world, tf)


def _xyt(msg: PoseWithCovarianceStamped) -> tuple[float, float, float]:
    p = msg.pose.pose
    return (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))


def test_observations_and_odometry_in_pose_out_with_the_odometrys_stamp(ros: RosHarness) -> None:
    truth = (2.0, 1.0, 0.5)
    r = _setup(
        ros, **{"initial.x": 1.8, "initial.y": 1.2, "initial.theta": 0.45,
                "initial.sigma_xy": 0.5, "initial.sigma_theta": 0.2, "vision_wait": 0.0})
    n = 40
    for k in range(n):
        t = 0.01 * k
        r.odom.publish(_odom(t))  # the robot stands: odometry does not move
        if k % 3 == 0:
            r.obs.publish(_observations(t, truth, ball=(3.0, 2.0)))
        r.pose.wait_count(k + 1)
    stamps = [m.header.stamp for m in r.pose.messages]
    assert stamps == [sec_to_stamp(0.01 * k) for k in range(n)]
    last = r.pose.messages[-1]
    assert last.header.frame_id == "field"
    x, y, th = _xyt(last)
    assert math.dist((x, y), truth[:2]) < 0.02, "the fused pose did not reach the vision fixes"
    assert abs(th - truth[2]) < 0.01
    cov = last.pose.covariance
    assert 0.0 < cov[0] < 0.25 and 0.0 < cov[7] < 0.25 and 0.0 < cov[35] < 0.04
    assert cov[14] == cov[21] == cov[28] == 1e6
    assert r.node.fixes["arcs"] > 0 and not r.node.rejections
    # map -> odom: with the odom pose at its origin, the transform is the pose itself
    t_msg = r.tf.wait(lambda m: m.transforms[0].header.stamp == last.header.stamp)
    tr = t_msg.transforms[0]
    assert tr.header.frame_id == "field" and tr.child_frame_id == "cyan/r1/odom"
    assert (tr.transform.translation.x, tr.transform.translation.y) == pytest.approx((x, y))
    # the local world: own pose and the ball in the field frame
    w = r.world.wait(lambda m: m.ball_visible and m.header.stamp == sec_to_stamp(0.39))
    assert w.team == "cyan" and w.robot == "r1" and w.header.frame_id == "field"
    assert w.ball.kind == WorldObject.BALL
    assert (w.ball.position.x, w.ball.position.y) == pytest.approx((3.0, 2.0), abs=0.03)
    assert 0.0 < w.ball.confidence <= 0.8 and w.ball.covariance[0] > 0.0
    assert 0.0 < w.pose_confidence <= 1.0


def test_the_local_world_says_whether_a_head_holds_the_ball(ros: RosHarness) -> None:
    """``has_ball`` from the newest kicker state (a team-mate reads it in the world model); a
    kicker state with an impossible head is refused and changes nothing."""
    truth = (1.0, 0.0, 0.0)
    r = _setup(ros, **{"initial.x": 1.0, "initial.y": 0.0, "initial.theta": 0.0,
                       "vision_wait": 0.0})
    kicker = ros.publisher(KickerState, f"{NS}/kicker_state", qos.STATE)
    ros.wait_for_subscribers(kicker)
    seen: list[bool] = []
    for k, head in enumerate((KickerState.NO_HEAD, 1, 7, KickerState.NO_HEAD)):
        state = KickerState(ball_head=head)
        state.header.stamp = sec_to_stamp(0.1 * k)
        kicker.publish(state)
        # the state first: a node's subscriptions are taken in their order, but the two
        # publishers' messages may come in either; wait until the node has this one
        held = head != KickerState.NO_HEAD
        if head == 7:
            ros.spin_until(lambda: bool(r.node.rejections), timeout=5.0)
        else:
            ros.spin_until(lambda: r.node._has_ball == held, timeout=5.0)  # noqa: B023
        stamp = sec_to_stamp(0.1 * k)
        r.odom.publish(_odom(0.1 * k, *truth))
        r.obs.publish(_observations(0.1 * k, truth))
        w = r.world.wait(lambda m: m.header.stamp == stamp)  # noqa: B023
        seen.append(w.has_ball)
    assert seen == [False, True, True, False]
    assert any("ball_head 7" in reason for reason in r.node.rejections)


def test_the_map_to_odom_transform_follows_odometry(ros: RosHarness) -> None:
    r = _setup(
        ros, **{"initial.x": -2.0, "initial.y": 1.0, "initial.theta": math.pi / 2,
                "vision_wait": 0.0})
    r.odom.publish(_odom(0.0, 0.0, 0.0, 0.0))
    r.odom.publish(_odom(0.01, 1.0, 0.0, 0.0))  # 1 m forward in the odom frame
    p = r.pose.wait_count(2)[-1]
    # forward is +y in the field for this robot
    assert _xyt(p) == pytest.approx((-2.0, 2.0, math.pi / 2), abs=1e-9)
    tr = r.tf.wait(lambda m: m.transforms[0].header.stamp == p.header.stamp).transforms[0]
    yaw = quaternion_to_yaw(tr.transform.rotation)
    # field <- odom applied to the odom pose (1, 0) gives the field pose
    fx = tr.transform.translation.x + math.cos(yaw) * 1.0
    fy = tr.transform.translation.y + math.sin(yaw) * 1.0
    assert (fx, fy) == pytest.approx((-2.0, 2.0), abs=1e-9)


def test_garbage_observations_are_rejected_without_moving_the_pose(ros: RosHarness) -> None:
    start = (4.8, 3.0, 0.3)  # near the FRONT_LEFT corner: inside the flag ring
    r = _setup(
        ros, **{"initial.x": start[0], "initial.y": start[1], "initial.theta": start[2],
                "vision_wait": 0.0})
    r.odom.publish(_odom(0.0))
    ref = _xyt(r.pose.wait_count(1)[0])
    assert ref == pytest.approx(start)
    other = (4.65, 2.9, 0.33)  # a real fix would move the pose towards here

    def nan_bearing(t: float) -> VisionObservations:
        m = _observations(t, other, flags=False)
        m.goals[0].left_bearing = math.nan
        return m

    def impossible_angle(t: float) -> VisionObservations:
        m = _observations(t, other, flags=False)
        m.goals[1].right_bearing = 7.5
        return m

    def left_right_swapped(t: float) -> VisionObservations:
        m = _observations(t, other, flags=False)
        g = m.goals[1]
        g.left_bearing, g.right_bearing = g.right_bearing, g.left_bearing
        return m

    def flag_where_none_can_be(t: float) -> VisionObservations:
        m = _observations(t, other, flags=False)
        m.goals = [m.goals[0]]  # one goal only: no arcs, the flag alone would move the pose
        m.flags.append(FlagObservation(flag=FlagObservation.FRONT_LEFT, bearing=0.5,
                                       distance=25.0, has_distance=True, confidence=1.0))
        return m

    bad = [nan_bearing, impossible_angle, left_right_swapped, flag_where_none_can_be]
    for k, make in enumerate(bad, start=1):
        before = sum(r.node.rejections.values())
        t = 0.01 * k
        r.obs.publish(make(t))  # stamped ahead of the odometry: fused with the odometry of t
        ros.spin_for(0.1)
        r.odom.publish(_odom(t))
        p = r.pose.wait_count(k + 1)[-1]
        assert sum(r.node.rejections.values()) > before, f"{make.__name__} was not rejected"
        assert _xyt(p) == pytest.approx(ref, abs=1e-12), f"{make.__name__} moved the pose"
    reasons = " | ".join(r.node.rejections)
    assert "not a finite angle" in reasons and "left" in reasons and "no corner flag" in reasons
    assert not r.node.fixes
    # a good observation still moves it
    r.obs.publish(_observations(0.05, other))
    ros.spin_for(0.1)
    r.odom.publish(_odom(0.05))
    p = r.pose.wait_count(len(bad) + 2)[-1]
    assert math.dist(_xyt(p)[:2], ref[:2]) > 0.01 and r.node.fixes["flag"] == 1


def _lockstep(ros: RosHarness, **extra: Any) -> Rig:
    r = _setup(
        ros, **{"fusion": "eq41", "vision_period": 0.03, "vision_wait": 3.0, **extra})
    # tick 0 is an image tick: its observations come first here
    r.obs.publish(_observations(0.0, (0.0, 0.0, 0.0)))
    ros.spin_for(0.1)
    r.odom.publish(_odom(0.0))
    r.pose.wait_count(1)
    for k in (1, 2):  # no image due: answered at once
        r.odom.publish(_odom(0.01 * k))
        r.pose.wait_count(k + 1, timeout=1.0)
    return r


def test_lockstep_waits_for_the_image_ticks_observations(ros: RosHarness) -> None:
    r = _lockstep(ros)
    truth = (1.0, 0.5, 0.2)
    r.odom.publish(_odom(0.03))  # an image tick: the pose waits for that image's observations
    ros.spin_for(0.5)
    assert len(r.pose.messages) == 3, "the pose of an image tick went out without its image"
    r.obs.publish(_observations(0.03, truth))
    p = r.pose.wait_count(4)[-1]
    assert p.header.stamp == sec_to_stamp(0.03)
    # eq. 41 with the late observation used for this very tick
    assert _xyt(p) == pytest.approx(tuple(0.1 * v for v in truth), abs=1e-9)
    assert r.node.vision_timeouts == 0 and r.node.fixes["arcs"] == 2


def test_lockstep_observations_first_give_the_same_pose(ros: RosHarness) -> None:
    r = _lockstep(ros)
    truth = (1.0, 0.5, 0.2)
    r.obs.publish(_observations(0.03, truth))  # the other order: observations before odometry
    ros.spin_for(0.2)
    r.odom.publish(_odom(0.03))
    p = r.pose.wait_count(4)[-1]
    assert p.header.stamp == sec_to_stamp(0.03)
    assert _xyt(p) == pytest.approx(tuple(0.1 * v for v in truth), abs=1e-9)


def test_lockstep_falls_back_after_vision_wait_and_counts(ros: RosHarness) -> None:
    r = _lockstep(ros, vision_wait=0.3)
    r.odom.publish(_odom(0.03))  # image tick, but no observations come
    p = r.pose.wait_count(4, timeout=3.0)[-1]
    assert p.header.stamp == sec_to_stamp(0.03)
    assert r.node.vision_timeouts == 1
    assert _xyt(p) == pytest.approx((0.0, 0.0, 0.0))


def test_bad_parameters_are_refused(ros: RosHarness) -> None:
    from rclpy.parameter import Parameter

    from omni_runtime.params import ParameterError

    with pytest.raises(ParameterError, match="fusion"):
        ros.add_node(LocalizationNode, "bad", namespace=NS,
                     parameter_overrides={"fusion": "particles"})
    with pytest.raises(ParameterError, match="flag_inner"):
        ros.add_node(LocalizationNode, "bad2", namespace=NS,
                     parameter_overrides={"flags.inner": 4.0, "flags.outer": 3.0})
    node = ros.add_node(LocalizationNode, "localization", namespace=NS)
    [res] = node.set_parameters([Parameter("gate", value=-1.0)])
    assert not res.successful
    # a combination no range catches is logged and the running settings stay
    [res] = node.set_parameters([Parameter("flags.inner", value=5.0)])
    assert node.localizer.config.flag_inner == 3.0
    [res] = node.set_parameters([Parameter("flags.inner", value=2.0)])
    assert res.successful and node.localizer.config.flag_inner == 2.0
