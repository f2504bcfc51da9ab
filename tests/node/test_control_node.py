"""Control node through the harness: pose and goal in, voltages out, never past the limits."""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import MotionGoal, MotionStatus, MotorVoltages, Waypoint

from omni_control.node import ControlNode
from omni_runtime import qos
from omni_runtime.convert import yaw_to_quaternion
from omni_runtime.node import sec_to_stamp
from omni_runtime.testing import RosHarness

NS = "/cyan/r1"


def _pose(t: float, x: float, y: float, theta: float, frame: str = "field"
          ) -> PoseWithCovarianceStamped:
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(theta)
    return msg


def _setup(ros: RosHarness, **params: object) -> tuple[Any, Any, Any, Any, Any]:
    node = ros.add_node(ControlNode, "control", namespace=NS, parameter_overrides=params)
    pose = ros.publisher(PoseWithCovarianceStamped, f"{NS}/pose", qos.SENSOR)
    goal = ros.publisher(MotionGoal, f"{NS}/motion_goal", qos.LATCHED)
    volts = ros.subscribe(MotorVoltages, f"{NS}/motor_voltages")
    status = ros.subscribe(MotionStatus, f"{NS}/motion_status", qos.STATE)
    ros.wait_for_subscribers(pose)
    ros.wait_for_subscribers(goal)
    ros.wait_for_publishers(f"{NS}/motor_voltages")
    return node, pose, goal, volts, status


def test_pose_and_goal_in_voltages_out_within_limits(ros: RosHarness) -> None:
    node, pose, goal, volts, status = _setup(ros, **{"position.kp": 500.0})
    goal.publish(MotionGoal(goal_id=7, type=MotionGoal.POINT, waypoints=[Waypoint(x=3.0, y=1.0)],
                            heading_mode=MotionGoal.HEADING_FIXED, heading=1.0))
    ros.spin_for(0.2)
    for k in range(20):
        pose.publish(_pose(0.01 * k, 0.0, 0.0, 0.0))
        volts.wait_count(k + 1)
    u_max = node.params["robot.u_max"]
    for msg in volts.messages:
        assert all(math.isfinite(v) and abs(v) <= u_max + 1e-9 for v in msg.voltages)
    # stamped with the pose they answer
    assert [m.header.stamp for m in volts.messages] == [sec_to_stamp(0.01 * k) for k in range(20)]
    last = volts.messages[-1].voltages
    assert max(abs(v) for v in last) > 1.0, "a goal 3 m away gave no drive"
    # the robot is pushed towards +x, +y: force direction alpha * sum u_i R D_i
    from omni_kinematics.geometry import drive_directions

    fx, fy = (drive_directions(0.0).T @ last).tolist()
    assert fx > 0 and fy > 0 and math.isclose(math.atan2(fy, fx), math.atan2(1.0, 3.0),
                                              abs_tol=0.3)
    s = status.wait(lambda m: m.goal_id == 7 and m.status == MotionStatus.MOVING)
    assert s.distance_to_goal > 3.0


def test_non_finite_or_wrong_frame_pose_never_reaches_the_voltages(ros: RosHarness) -> None:
    node, pose, goal, volts, status = _setup(ros)
    goal.publish(MotionGoal(goal_id=1, type=MotionGoal.POINT, waypoints=[Waypoint(x=2.0, y=0.0)],
                            heading_mode=MotionGoal.HEADING_HOLD))
    ros.spin_for(0.2)
    bad = [_pose(0.00, math.nan, 0.0, 0.0), _pose(0.01, 0.0, math.inf, 0.0),
           _pose(0.02, 0.0, 0.0, math.nan), _pose(0.03, 1e308 * 10, 0.0, 0.0),
           _pose(0.04, 0.0, 0.0, 0.0, frame="cyan/r1/odom")]
    for k, msg in enumerate(bad):
        pose.publish(msg)
        volts.wait_count(k + 1)
    assert all(list(m.voltages) == [0.0, 0.0, 0.0] for m in volts.messages)
    status.wait(lambda m: m.status == MotionStatus.FAULT)
    assert sum(node.rejections.values()) >= 5
    for k in range(5, 10):  # the controller still works afterwards
        pose.publish(_pose(0.01 * k, 0.0, 0.0, 0.0))
        volts.wait_count(k + 1)
    after = volts.messages[-1]
    assert all(math.isfinite(v) for v in after.voltages) and any(after.voltages)


def test_malformed_goals_are_refused_and_the_old_goal_kept(ros: RosHarness) -> None:
    node, pose, goal, volts, status = _setup(ros)
    goal.publish(MotionGoal(goal_id=1, type=MotionGoal.POINT, waypoints=[Waypoint(x=2.0, y=0.0)],
                            heading_mode=MotionGoal.HEADING_HOLD))
    ros.spin_for(0.2)
    for bad in (MotionGoal(goal_id=2, type=MotionGoal.POINT, waypoints=[]),
                MotionGoal(goal_id=3, type=42, waypoints=[Waypoint(x=1.0)]),
                MotionGoal(goal_id=4, type=MotionGoal.POINT, heading_mode=9,
                           waypoints=[Waypoint(x=1.0)]),
                MotionGoal(goal_id=5, type=MotionGoal.POINT, waypoints=[Waypoint(x=math.nan)]),
                MotionGoal(goal_id=6, type=MotionGoal.TRAJECTORY,
                           waypoints=[Waypoint(x=0.0, t=1.0), Waypoint(x=1.0, t=0.5)])):
        before = sum(node.rejections.values())
        goal.publish(bad)  # latched, depth 1: one at a time
        ros.spin_until(lambda b=before: bool(sum(node.rejections.values()) > b),  # type: ignore[misc]
                       what=f"goal {bad.goal_id} refused",
                       status=lambda: str(dict(node.rejections)))
    pose.publish(_pose(0.0, 0.0, 0.0, 0.0))
    volts.wait_count(1)
    s = status.wait(lambda m: m.status == MotionStatus.MOVING)
    assert s.goal_id == 1, "a refused goal replaced the good one"


def test_gains_can_change_at_run_time_and_bad_ones_are_refused(ros: RosHarness) -> None:
    from rclpy.parameter import Parameter

    node, *_ = _setup(ros)
    [ok] = node.set_parameters([Parameter("position.kp", value=50.0)])
    assert ok.successful and node._controller.gains.kp_xy == 50.0
    [bad] = node.set_parameters([Parameter("heading.kd", value=-1.0)])
    assert not bad.successful and node._controller.gains.kd_theta == 10.0
