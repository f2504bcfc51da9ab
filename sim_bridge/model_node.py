"""Model bridge: the robots' hardware stood in for by the dynamics model of eq. 12-17 (no pybullet).

For calibration, controller tests and benches that need the chapter's plant exactly, not a
physics engine. Per robot (namespace ``/<team>/<robot>``) it serves the hardware flows of
DESIGN.md: ``motor_voltages`` in, passive-wheel encoders ``joint_states`` out; and, standing in for
a perfect self-localization block plus the chapter's additive white Gaussian noise (Fig. 6,
eq. 42-43), a ``pose`` in the field frame. Globally it publishes ``/clock`` and
``/sim/ground_truth``.

Time (DESIGN.md): in ``lockstep`` it publishes tick k, waits until every robot's voltages stamped
t_k have arrived (at most ``lockstep_timeout`` wall seconds; then it goes on and the watchdog of
:class:`~sim_bridge.lockstep.Lockstep` holds or zeroes the late robot), and steps the model by one
control period. In ``realtime`` it steps on a wall-clock timer with the newest commands.
"""

from __future__ import annotations

import random
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import GroundTruth, GroundTruthRobot, MotorVoltages
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.node import ROBOT_PARAMS, robot_params_from
from omni_kinematics.odometry import passive_wheel_matrix
from omni_runtime import qos
from omni_runtime.convert import yaw_to_quaternion
from omni_runtime.names import FIELD_FRAME, parse_robot_namespace
from omni_runtime.node import OmniNode, sec_to_stamp, stamp_to_sec
from omni_runtime.params import Param, ParameterError
from sim_bridge.lockstep import Lockstep

__all__ = ["ModelBridgeNode"]

_SUBSTEP = 1e-3  # s: encoder integration step (the model's own RK4 bound)


class _Robot:
    """One robot: its model, encoder angles and topics."""

    def __init__(self, node: ModelBridgeNode, ns: str, pose: tuple[float, float, float]) -> None:
        self.ns = ns
        self.team, self.name = parse_robot_namespace(ns)
        self.model = OmniDynamics(node.robot, *pose)
        self.angles = np.zeros(3)
        self.joints = node.create_publisher(JointState, f"{ns}/joint_states", qos.SENSOR)
        self.pose = node.create_publisher(PoseWithCovarianceStamped, f"{ns}/pose", qos.SENSOR)
        node.create_subscription(MotorVoltages, f"{ns}/motor_voltages",
                                 lambda m: node.on_voltages(ns, m), qos.COMMAND)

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


class ModelBridgeNode(OmniNode):
    """Hardware stand-in on the dynamics model (see module docstring)."""

    PARAMS = (
        *ROBOT_PARAMS,
        Param("robots", ["/cyan/r1"], "robot namespaces /<team>/<robot>"),
        Param("poses", [0.0, 0.0, 0.0], "start poses x, y, theta per robot, field frame (m, rad)"),
        Param("rate", 100.0, "control rate: ticks per sim second, Hz", min=10.0, max=2000.0),
        Param("mode", "lockstep", "lockstep or realtime (DESIGN.md Time)",
              choices=("lockstep", "realtime")),
        Param("lockstep_timeout", 1.0, "wall seconds to wait for a tick's commands",
              min=0.001, max=60.0),
        Param("watchdog", 0.15, "sim seconds without commands before a robot is zeroed, s",
              min=0.01, max=10.0),
        Param("pose_noise_xy", 0.0, "std. dev. of the AWGN on the published pose, m (eq. 42)",
              min=0.0, max=1.0),
        Param("pose_noise_theta", 0.0, "std. dev. of the AWGN on the published heading, rad",
              min=0.0, max=1.0),
        Param("seed", 1, "noise seed", min=0, max=2**31 - 1),
        Param("duration", 0.0, "stop stepping after this sim time, s (0: run forever)",
              min=0.0, max=1e6),
    )

    def __init__(self, name: str = "model_bridge", **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        namespaces = p["robots"]
        poses = p["poses"]
        if len(poses) not in (3, 3 * len(namespaces)):
            raise ParameterError(
                f"{self.get_fully_qualified_name()}: parameter 'poses' has {len(poses)} values; "
                f"allowed: 3 or 3 per robot ({3 * len(namespaces)})")
        if len(poses) == 3:
            poses = list(poses) * len(namespaces)
        self.robot = robot_params_from(p)
        self._rng = random.Random(p["seed"])
        self._lockstep = Lockstep(namespaces, 1.0 / p["rate"], self.robot.u_max, p["watchdog"])
        self._robots = {ns: _Robot(self, ns, (poses[3 * i], poses[3 * i + 1], poses[3 * i + 2]))
                        for i, ns in enumerate(namespaces)}
        self._clock_pub = self.create_publisher(ClockMsg, "/clock", qos.SENSOR)
        self._truth = self.create_publisher(GroundTruth, "/sim/ground_truth", qos.SENSOR)
        self._realtime = p["mode"] == "realtime"
        self._tick_wall = time.monotonic()
        self._finished = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = 1.0 / p["rate"] if self._realtime else 0.05
        self.create_timer(period, self._on_timer, clock=steady)
        self._publish_tick()

    @property
    def lockstep(self) -> Lockstep:
        return self._lockstep

    def on_voltages(self, ns: str, msg: MotorVoltages) -> None:
        ok = self._lockstep.command(ns, stamp_to_sec(msg.header.stamp), list(msg.voltages),
                                    any_tick=self._realtime)
        if not ok:
            self.reject(f"{ns}: voltages refused (stale stamp or non-finite)")
            return
        if not self._realtime and self._lockstep.ready():
            self._step()

    def _on_timer(self) -> None:
        if self._realtime:
            self._step()
        elif time.monotonic() - self._tick_wall > self.params["lockstep_timeout"]:
            missing = ", ".join(self._lockstep.missing())
            self.get_logger().warning(f"tick {self._lockstep.tick}: no command from {missing}; "
                                      "going on", throttle_duration_sec=5.0)
            self._step()

    def _step(self) -> None:
        if self._finished:
            return
        before = set(self._lockstep.zeroed())
        voltages = self._lockstep.advance()
        for ns in set(self._lockstep.zeroed()) - before:
            self.get_logger().warning(f"watchdog: no voltages from {ns} for "
                                      f"{self.params['watchdog']:.2f} s; motors zeroed")
        for ns, robot in self._robots.items():
            robot.step(voltages[ns], self._lockstep.dt)
        duration = self.params["duration"]
        if duration > 0.0 and self._lockstep.time >= duration - 1e-9:
            self._finished = True
        self._publish_tick()

    def _publish_tick(self) -> None:
        self._tick_wall = time.monotonic()
        t = self._lockstep.time
        stamp = sec_to_stamp(t)
        self._clock_pub.publish(ClockMsg(clock=stamp))
        truth = GroundTruth(tick=self._lockstep.tick)
        truth.header.stamp = stamp
        truth.header.frame_id = FIELD_FRAME
        sxy, sth = self.params["pose_noise_xy"], self.params["pose_noise_theta"]
        for robot in self._robots.values():
            m = robot.model
            truth.robots.append(GroundTruthRobot(team=robot.team, robot=robot.name, x=m.x, y=m.y,
                                                 theta=m.theta, vx=m.vx, vy=m.vy,
                                                 omega=m.omega))
            joints = JointState(name=["odo1", "odo2", "odo3"],
                                position=[float(a) for a in robot.angles],
                                velocity=[float(r) for r in robot.wheel_rates()])
            joints.header.stamp = stamp
            joints.header.frame_id = f"{robot.team}/{robot.name}/base_link"
            pose = PoseWithCovarianceStamped()
            pose.header.stamp = stamp
            pose.header.frame_id = FIELD_FRAME
            pose.pose.pose.position.x = m.x + self._rng.gauss(0.0, sxy) if sxy else m.x
            pose.pose.pose.position.y = m.y + self._rng.gauss(0.0, sxy) if sxy else m.y
            theta = m.theta + self._rng.gauss(0.0, sth) if sth else m.theta
            pose.pose.pose.orientation = yaw_to_quaternion(theta)
            cov = [0.0] * 36
            cov[0] = cov[7] = max(sxy * sxy, 1e-8)
            cov[35] = max(sth * sth, 1e-8)
            pose.pose.covariance = cov
            robot.joints.publish(joints)
            robot.pose.publish(pose)
        self._truth.publish(truth)

    def diagnostic_values(self) -> dict[str, str]:
        return {"tick": str(self._lockstep.tick), "sim_time": f"{self._lockstep.time:.3f}",
                "zeroed": ",".join(self._lockstep.zeroed()),
                **{f"lockstep: {k}": str(v) for k, v in self._lockstep.rejected.items()}}
