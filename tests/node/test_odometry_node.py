"""Odometry node through the harness: encoders in, odometry out; bad samples refused."""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from omni_kinematics.geometry import RobotParams
from omni_kinematics.node import OdometryNode
from omni_kinematics.odometry import passive_wheel_matrix
from omni_runtime.convert import quaternion_to_yaw
from omni_runtime.node import sec_to_stamp
from omni_runtime.testing import RosHarness

NS = "/cyan/r1"


def _joints(t: float, angles: np.ndarray) -> JointState:
    msg = JointState(name=["odo1", "odo2", "odo3"], position=[float(a) for a in angles])
    msg.header.stamp = sec_to_stamp(t)
    return msg


def test_encoders_in_odometry_out(ros: RosHarness) -> None:
    ros.add_node(OdometryNode, "odometry", namespace=NS)
    pub = ros.publisher(JointState, f"{NS}/joint_states")
    inbox = ros.subscribe(Odometry, f"{NS}/odom")
    ros.wait_for_subscribers(pub)
    ros.wait_for_publishers(f"{NS}/odom")
    p = RobotParams()
    # 1 s of constant field velocity (0.5, -0.2) m/s while turning at 0.3 rad/s, at 100 Hz.
    angles = np.zeros(3)
    theta = 0.0
    for k in range(101):
        pub.publish(_joints(k * 0.01, angles))
        inbox.wait_count(k + 1)  # lockstep: the next sample follows the answer
        for _ in range(10):  # fine integration of the passive-wheel rates
            rates = passive_wheel_matrix(theta, p.odo_L, p.odo_r) @ np.array([0.5, -0.2, 0.3])
            angles = angles + rates * 0.001
            theta += 0.3 * 0.001
    msgs = inbox.wait_count(101, timeout=15.0)
    last = msgs[-1]
    assert last.header.frame_id == "cyan/r1/odom"
    assert last.child_frame_id == "cyan/r1/base_link"
    assert math.isclose(last.pose.pose.position.x, 0.5 * 1.0, abs_tol=2e-3)
    assert math.isclose(last.pose.pose.position.y, -0.2 * 1.0, abs_tol=2e-3)
    assert math.isclose(quaternion_to_yaw(last.pose.pose.orientation), 0.3, abs_tol=1e-3)
    # covariance grows with the distance travelled
    assert last.pose.covariance[0] > msgs[1].pose.covariance[0] > 0.0
    # body-frame twist: speed magnitude matches |v|
    speed = math.hypot(last.twist.twist.linear.x, last.twist.twist.linear.y)
    assert math.isclose(speed, math.hypot(0.5, 0.2), rel_tol=0.02)


def test_bad_samples_are_refused_and_leave_the_pose(ros: RosHarness) -> None:
    node = ros.add_node(OdometryNode, "odometry", namespace=NS)
    pub = ros.publisher(JointState, f"{NS}/joint_states")
    inbox = ros.subscribe(Odometry, f"{NS}/odom")
    ros.wait_for_subscribers(pub)
    ros.wait_for_publishers(f"{NS}/odom")
    pub.publish(_joints(1.0, np.zeros(3)))
    pub.publish(_joints(1.01, np.array([0.1, 0.1, 0.1])))
    good = inbox.wait_count(2)[-1]
    bad = [
        _joints(1.02, np.array([math.nan, 0.0, 0.0])),
        _joints(1.03, np.array([math.inf, 0.0, 0.0])),
        _joints(1.005, np.array([0.2, 0.2, 0.2])),  # older than the last
        JointState(name=["a", "b", "c"], position=[0.0, 0.0, 0.0]),
    ]
    for msg in bad:
        pub.publish(msg)
    ros.spin_until(lambda: sum(node.rejections.values()) >= 4, what="four rejections",
                   status=lambda: str(dict(node.rejections)))
    assert len(inbox.messages) == 2, "a refused sample produced odometry"
    pub.publish(_joints(1.04, np.array([0.1, 0.1, 0.1])))
    after = inbox.wait_count(3)[-1]
    assert after.pose.pose == good.pose.pose, "the refused samples moved the pose"
