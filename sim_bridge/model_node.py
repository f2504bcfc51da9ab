"""Model bridge: the robots' hardware stood in for by the dynamics model of eq. 12-17 (no pybullet).

For calibration, controller tests and benches that need the chapter's plant exactly, not a
physics engine. Per robot (namespace ``/<team>/<robot>``) it serves the hardware flows of
DESIGN.md: ``motor_voltages`` in, passive-wheel encoders ``joint_states`` out; and, standing in for
a perfect self-localization block plus the chapter's additive white Gaussian noise (Fig. 6,
eq. 42-43), a ``pose`` in the field frame. Globally it publishes ``/clock`` and
``/sim/ground_truth``.

Time: lockstep or realtime, as every bridge (:mod:`sim_bridge.bridge`).
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import JointState

from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.node import ROBOT_PARAMS, robot_params_from
from omni_kinematics.odometry import passive_wheel_matrix
from omni_runtime import qos
from omni_runtime.convert import yaw_to_quaternion
from omni_runtime.names import FIELD_FRAME, parse_robot_namespace
from omni_runtime.params import Param
from sim_bridge.bridge import BRIDGE_PARAMS, BridgeNode
from sim_bridge.lockstep import Voltages

__all__ = ["ModelBridgeNode", "noisy_pose"]

_SUBSTEP = 1e-3  # s: encoder integration step (the model's own RK4 bound)


class _Robot:
    """One robot: its model, encoder angles and sensor topics."""

    def __init__(self, node: ModelBridgeNode, ns: str, pose: tuple[float, float, float]) -> None:
        self.ns = ns
        self.team, self.name = parse_robot_namespace(ns)
        self.model = OmniDynamics(node.robot, *pose)
        self.angles = np.zeros(3)
        self.joints = node.create_publisher(JointState, f"{ns}/joint_states", qos.SENSOR)
        self.pose = node.create_publisher(PoseWithCovarianceStamped, f"{ns}/pose", qos.SENSOR)

    def wheel_rates(self) -> np.ndarray:
        p, m = self.model.params, self.model
        return passive_wheel_matrix(m.theta, p.odo_L, p.odo_r, p.odo_offset) @ np.array(
            [m.vx, m.vy, m.omega])

    def step(self, u: tuple[float, float, float], dt: float) -> None:
        n = max(1, round(dt / _SUBSTEP))
        h = dt / n
        rates = self.wheel_rates()
        for _ in range(n):
            self.model.step(u, h)
            new = self.wheel_rates()
            self.angles += 0.5 * (rates + new) * h
            rates = new


class ModelBridgeNode(BridgeNode):
    """Hardware stand-in on the dynamics model (see module docstring)."""

    PARAMS = (
        *ROBOT_PARAMS,
        *BRIDGE_PARAMS,
        Param("pose_noise_xy", 0.0, "std. dev. of the AWGN on the published pose, m (eq. 42)",
              min=0.0, max=1.0),
        Param("pose_noise_theta", 0.0, "std. dev. of the AWGN on the published heading, rad",
              min=0.0, max=1.0),
    )

    def __init__(self, name: str = "model_bridge", **kw: Any) -> None:
        super().__init__(name, **kw)
        self.robot = robot_params_from(self.params)
        self._rng = random.Random(self.params["seed"])
        self._robots = {ns: _Robot(self, ns, pose)
                        for ns, pose in zip(self.namespaces, self.start_poses, strict=True)}
        self.sensor_publishers = [r.joints for r in self._robots.values()]
        self.start()

    def u_max(self) -> float:
        return float(self.params["robot.u_max"])

    def advance(self, voltages: dict[str, Voltages], dt: float) -> None:
        for ns, robot in self._robots.items():
            robot.step(voltages[ns], dt)

    def robot_truth(self, ns: str) -> tuple[float, float, float, float, float, float]:
        m = self._robots[ns].model
        return (m.x, m.y, m.theta, m.vx, m.vy, m.omega)

    def publish_sensors(self, stamp: TimeMsg) -> None:
        sxy, sth = self.params["pose_noise_xy"], self.params["pose_noise_theta"]
        for robot in self._robots.values():
            m = robot.model
            joints = JointState(name=["odo1", "odo2", "odo3"],
                                position=[float(a) for a in robot.angles],
                                velocity=[float(r) for r in robot.wheel_rates()])
            joints.header.stamp = stamp
            joints.header.frame_id = f"{robot.team}/{robot.name}/base_link"
            robot.joints.publish(joints)
            robot.pose.publish(noisy_pose(stamp, (m.x, m.y, m.theta), sxy, sth, self._rng))


def noisy_pose(stamp: TimeMsg, pose: tuple[float, float, float], sigma_xy: float,
               sigma_theta: float, rng: random.Random) -> PoseWithCovarianceStamped:
    """A perfect self-localization block plus the chapter's AWGN (Fig. 6, eq. 42-43)."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = FIELD_FRAME
    x, y, theta = pose
    if sigma_xy:
        x, y = x + rng.gauss(0.0, sigma_xy), y + rng.gauss(0.0, sigma_xy)
    if sigma_theta:
        theta += rng.gauss(0.0, sigma_theta)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(theta)
    cov = [0.0] * 36
    cov[0] = cov[7] = max(sigma_xy * sigma_xy, 1e-8)
    cov[35] = max(sigma_theta * sigma_theta, 1e-8)
    msg.pose.covariance = cov
    return msg
