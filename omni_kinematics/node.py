"""Odometry node: passive-wheel encoders (``JointState``) in, ``nav_msgs/Odometry`` and TF out.

Subscribes ``joint_states`` (the three passive wheels, cumulative angles in rad) and publishes, for
each sample and stamped with it, ``odom`` in the robot's odom frame (eq. 39 via
:class:`~omni_kinematics.odometry.PassiveOdometry`) with a covariance that grows with the distance
and rotation travelled, and the ``odom -> base_link`` transform on ``/tf``. A sample with missing
wheels, non-finite angles or a stamp not newer than the last is refused and counted, and the
pose is left as it was. ``joint_states`` is taken raw and read by
:func:`omni_runtime.cdr.joint_state` (bytes that do not decode are refused and counted too).
"""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from omni_kinematics.geometry import RobotParams, wrap_angle
from omni_kinematics.odometry import PassiveOdometry
from omni_runtime import cdr, qos
from omni_runtime.convert import set_yaw
from omni_runtime.names import base_frame, odom_frame, parse_robot_namespace
from omni_runtime.node import OmniNode, StampOrder, all_finite
from omni_runtime.params import Param, section_params, section_values

__all__ = ["ROBOT_PARAMS", "OdometryNode", "robot_params_from"]

_ROBOT_LIMITS: dict[str, tuple[float, float, str]] = {
    "L": (0.05, 0.5, "drive-wheel distance from the centre of mass, m (eq. 2)"),
    "r": (0.01, 0.2, "drive-wheel radius, m (eq. 11)"),
    "m": (1.0, 80.0, "robot mass, kg (eq. 12)"),
    "J": (0.01, 20.0, "moment of inertia about the vertical axis, kg m^2 (eq. 12)"),
    "alpha": (0.01, 100.0, "motor force per volt, N/V (eq. 13)"),
    "beta": (0.01, 500.0, "motor force per m/s of wheel speed, N s/m (eq. 13)"),
    "u_max": (1.0, 60.0, "motor voltage limit, V"),
    "odo_L": (0.05, 0.5, "passive odometry wheel distance from the centre, m (eq. 39)"),
    "odo_r": (0.005, 0.1, "passive odometry wheel radius, m (eq. 39)"),
    "odo_offset": (-math.pi, math.pi, "passive wheel angle from its drive wheel, rad (5.4)"),
}

#: ``robot.*`` parameters shared by every node that needs the robot's physics.
ROBOT_PARAMS: tuple[Param, ...] = section_params("robot", RobotParams(), _ROBOT_LIMITS)


def robot_params_from(params: dict[str, Any]) -> RobotParams:
    """The :class:`RobotParams` of a node's declared ``robot.*`` parameters."""
    return RobotParams.from_mapping(section_values("robot", params))


class OdometryNode(OmniNode):
    """Encoders -> odometry (see module docstring)."""

    PARAMS = (
        *ROBOT_PARAMS,
        Param("wheels", ["odo1", "odo2", "odo3"], "JointState names of passive wheels 1..3"),
        Param("publish_tf", True, "publish the odom -> base_link transform on /tf"),
        Param("variance_per_metre", 1e-4, "xy variance added per metre travelled, m^2/m",
              min=0.0, max=1.0),
        Param("variance_per_radian", 1e-4, "yaw variance added per radian turned, rad^2/rad",
              min=0.0, max=1.0),
        Param("odom_frame", "", "odom frame id; empty: <team>/<robot>/odom from the namespace"),
        Param("base_frame", "", "base frame id; empty: <team>/<robot>/base_link"),
    )

    def __init__(self, name: str = "odometry", **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        self._odo = PassiveOdometry(robot_params_from(p))
        try:
            team, robot = parse_robot_namespace(self.get_namespace())
            default_odom, default_base = odom_frame(team, robot), base_frame(team, robot)
        except ValueError:
            default_odom, default_base = "odom", "base_link"
        self._odom_frame = p["odom_frame"] or default_odom
        self._base_frame = p["base_frame"] or default_base
        self._last_stamp: float | None = None
        self._order = StampOrder()
        self._last_pose = (0.0, 0.0, 0.0)
        self._pub = self.create_publisher(Odometry, "odom", qos.SENSOR)
        self._tf = self.create_publisher(TFMessage, "/tf", qos.SENSOR) if p["publish_tf"] else None
        # raw: the few fields used are read from the bytes (omni_runtime.cdr: the message
        # rclpy would build costs more than the whole odometry step)
        self.create_subscription(JointState, "joint_states", self._on_joints, qos.SENSOR,
                                 raw=True, local_messages=True)

    def _on_joints(self, data: bytes | JointState) -> None:
        try:
            (sec, nanosec), names, positions = cdr.joint_state(data)
        except cdr.CdrError as err:
            self.reject(f"joint_states that do not decode: {err}")
            return
        try:
            index = [names.index(w) for w in self.params["wheels"]]
            angles = [positions[i] for i in index]
        except (ValueError, IndexError):
            self.reject("joint_states without the passive wheels' positions")
            return
        if not all_finite(angles):
            self.reject("non-finite encoder angle")
            return
        t = sec + nanosec * 1e-9
        order = self._order.check(t)
        if order == "stale":
            self.reject("encoder stamp not newer than the last")
            return
        if order == "jumped":  # a restarted simulator: the encoders start over too
            self.reject("encoder stamps jumped back in time: odometry restarted")
            self._odo = PassiveOdometry(robot_params_from(self.params))
            self._last_stamp = None
        dt = 0.0 if self._last_stamp is None else t - self._last_stamp
        self._last_stamp = t
        try:
            x, y, theta = self._odo.update(angles)
        except ValueError:
            self.reject("encoder angles jumped further than a wheel can turn between readings")
            return
        px, py, pth = self._last_pose
        self._last_pose = (x, y, theta)
        out = Odometry()
        stamp = out.header.stamp
        stamp.sec, stamp.nanosec = sec, nanosec
        out.header.frame_id = self._odom_frame
        out.child_frame_id = self._base_frame
        pose = out.pose.pose
        pose.position.x, pose.position.y = x, y
        set_yaw(pose.orientation, theta)
        var_xy = 1e-6 + self.params["variance_per_metre"] * self._odo.distance
        var_th = 1e-6 + self.params["variance_per_radian"] * self._odo.rotation
        cov = out.pose.covariance  # the new message's own zeros, filled in place
        cov[0] = cov[7] = var_xy
        cov[14] = cov[21] = cov[28] = 1e6  # z, roll, pitch: not estimated
        cov[35] = var_th
        if dt > 0.0:
            # Twist in the child (base_link) frame, REP-105.
            vx, vy = (x - px) / dt, (y - py) / dt
            c, s = math.cos(theta), math.sin(theta)
            out.twist.twist.linear.x = c * vx + s * vy
            out.twist.twist.linear.y = -s * vx + c * vy
            out.twist.twist.angular.z = wrap_angle(theta - pth) / dt
        self._pub.publish(out)
        if self._tf is not None:
            tf = TransformStamped()
            tf.header = out.header
            tf.child_frame_id = self._base_frame
            tf.transform.translation.x, tf.transform.translation.y = x, y
            tf.transform.rotation = pose.orientation
            tf_msg = TFMessage()
            tf_msg.transforms = [tf]
            self._tf.publish(tf_msg)
