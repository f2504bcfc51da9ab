"""Control node: fused pose and motion goal in, three motor voltages and a status out.

Subscribes ``pose`` (``PoseWithCovarianceStamped``, field frame) and ``motion_goal``
(``omni_msgs/MotionGoal``, latched; checked on arrival, started at the next pose). For every
pose, when it arrives (DESIGN.md "Time"), it runs
:class:`~omni_control.controller.OmniController` (eq. 25-30) and publishes ``motor_voltages``
stamped with the pose's stamp, so a lockstep simulator can match command and tick. The status
(``motion_status``) goes out when it changes and every ``status_period`` seconds.

Bad input never reaches a motor: a non-finite or wrong-frame pose gives zero voltages (FAULT);
a malformed goal is refused and the previous goal kept; every refusal is counted on
``/diagnostics``. Gains and limits may be changed at run time (the controller is rebuilt with the
same goal).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import MotionGoal, MotionStatus, MotorVoltages, Waypoint

from omni_control.controller import ControlGains, ControlOutput, OmniController, Status
from omni_control.goals import (
    Frame,
    Goal,
    Heading,
    LineGoal,
    PathGoal,
    PointGoal,
    TrajectoryGoal,
    VelocityGoal,
)
from omni_control.goals import Limits as GoalLimits
from omni_control.goals import Tolerance as GoalTolerance
from omni_control.spline import ClampedCubic
from omni_kinematics.geometry import wrap_angle
from omni_kinematics.node import ROBOT_PARAMS, robot_params_from
from omni_runtime import qos
from omni_runtime.convert import quaternion_to_yaw
from omni_runtime.names import FIELD_FRAME
from omni_runtime.node import OmniNode, StampOrder, all_finite, stamp_to_sec
from omni_runtime.params import Param

__all__ = ["ControlNode", "goal_from_msg"]

_STATUS = {Status.IDLE: MotionStatus.IDLE, Status.MOVING: MotionStatus.MOVING,
           Status.REACHED: MotionStatus.REACHED, Status.BLOCKED: MotionStatus.BLOCKED,
           Status.FAULT: MotionStatus.FAULT}


def _heading(msg: MotionGoal) -> Heading:
    mode = msg.heading_mode
    if mode == MotionGoal.HEADING_FIXED:
        return Heading.fixed(msg.heading)
    if mode == MotionGoal.HEADING_FACE_POINT:
        return Heading.face(msg.face_x, msg.face_y)
    if mode == MotionGoal.HEADING_ALONG_PATH:
        return Heading.along_path(msg.heading)
    if mode == MotionGoal.HEADING_CONSTANT_RATE:
        return Heading.constant_rate(msg.heading_rate)
    if mode == MotionGoal.HEADING_HOLD:
        return Heading.hold()
    raise ValueError(f"heading_mode {mode} is not one of HEADING_FIXED .. HEADING_HOLD (0-4)")


def _trajectory(points: list[Waypoint], limits: GoalLimits, heading: Heading,
                tolerance: GoalTolerance) -> TrajectoryGoal:
    """A C2 cubic spline through time-stamped waypoints, at rest at both ends
    (:class:`~omni_control.spline.ClampedCubic`)."""
    t = [p.t for p in points]
    if len(points) < 2 or any(b <= a for a, b in itertools.pairwise(t)):
        raise ValueError("a TRAJECTORY needs >= 2 waypoints with strictly increasing t")
    sx = ClampedCubic(t, [p.x for p in points])
    sy = ClampedCubic(t, [p.y for p in points])
    t0 = t[0]

    def fn(s: float) -> tuple[float, float, float, float]:
        tt = s + t0
        return (sx.value(tt), sy.value(tt), sx.slope(tt), sy.slope(tt))

    return TrajectoryGoal(fn=fn, duration_s=t[-1] - t0, limits=limits, heading=heading,
                          tolerance=tolerance)


def goal_from_msg(msg: MotionGoal, limits: GoalLimits, tolerance: GoalTolerance,
                  pose: tuple[float, float, float] | None) -> Goal | None:
    """The core goal of a MotionGoal; ValueError (with the reason) for a malformed one.

    Zero limits and tolerances in the message mean the node's defaults. STOP holds the position
    of ``pose`` (None before the first pose: idle).
    """
    values = [msg.heading, msg.face_x, msg.face_y, msg.heading_rate, msg.max_speed,
              msg.max_acceleration, msg.max_omega, msg.position_tolerance,
              msg.heading_tolerance, msg.velocity.linear.x, msg.velocity.linear.y,
              *(v for p in msg.waypoints for v in (p.x, p.y, p.theta, p.t))]
    if not all_finite(values):
        raise ValueError("non-finite number in the goal")
    if min(msg.max_speed, msg.max_acceleration, msg.max_omega, msg.position_tolerance,
           msg.heading_tolerance) < 0.0:
        raise ValueError("negative limit or tolerance")
    lim = GoalLimits(
        v_max=msg.max_speed or limits.v_max, a_max=msg.max_acceleration or limits.a_max,
        omega_max=msg.max_omega or limits.omega_max, alpha_max=limits.alpha_max)
    tol = GoalTolerance(position=msg.position_tolerance or tolerance.position,
                        heading=msg.heading_tolerance or tolerance.heading)
    heading = _heading(msg)
    pts = [(p.x, p.y) for p in msg.waypoints]
    kind = msg.type
    if kind == MotionGoal.STOP:
        if pose is None:
            return None
        return PointGoal(target=(pose[0], pose[1]), limits=lim, heading=Heading.hold(),
                         tolerance=tol)
    if kind in (MotionGoal.POINT, MotionGoal.LINE) and len(pts) != 1:
        raise ValueError(f"goal type {kind} needs exactly one waypoint, got {len(pts)}")
    if kind == MotionGoal.POINT:
        return PointGoal(target=pts[0], limits=lim, heading=heading, tolerance=tol)
    if kind == MotionGoal.LINE:
        if pose is None:
            raise ValueError("a LINE goal needs a pose to start from")
        return LineGoal(start=(pose[0], pose[1]), end=pts[0], limits=lim, heading=heading,
                        tolerance=tol)
    if kind == MotionGoal.PATH:
        return PathGoal(waypoints=tuple(pts), limits=lim, heading=heading, tolerance=tol)
    if kind == MotionGoal.TRAJECTORY:
        return _trajectory(list(msg.waypoints), lim, heading, tol)
    if kind == MotionGoal.VELOCITY:
        if msg.velocity_frame not in (MotionGoal.FRAME_FIELD, MotionGoal.FRAME_BODY):
            raise ValueError(f"velocity_frame {msg.velocity_frame} is not FIELD or BODY")
        frame = Frame.BODY if msg.velocity_frame == MotionGoal.FRAME_BODY else Frame.FIELD
        return VelocityGoal(velocity=(msg.velocity.linear.x, msg.velocity.linear.y),
                            frame=frame, limits=lim, heading=heading, tolerance=tol)
    raise ValueError(f"goal type {kind} is not one of STOP .. VELOCITY (0-5)")


class ControlNode(OmniNode):
    """Pose + goal -> voltages + status (see module docstring)."""

    PARAMS = (
        *ROBOT_PARAMS,
        Param("position.kp", 1.0, "position PID proportional gain, V/m (eq. 26)",
              min=0.0, max=1e4),
        Param("position.ki", 1.0, "position PID integral gain, V/(m s) (eq. 26)",
              min=0.0, max=1e4),
        Param("position.kd", 10.0, "position PID derivative gain, V s/m (eq. 26)",
              min=0.0, max=1e4),
        Param("position.tau", 0.02, "position derivative filter time constant, s",
              min=0.0, max=1.0),
        Param("heading.kp", 100.0, "heading PD proportional gain, V/rad (eq. 29)",
              min=0.0, max=1e4),
        Param("heading.kd", 10.0, "heading PD derivative gain, V s/rad (eq. 29)",
              min=0.0, max=1e4),
        Param("heading.tau", 0.02, "heading derivative filter time constant, s",
              min=0.0, max=1.0),
        Param("heading.w_max", 10.0, "limit of the heading voltage w, V (chapter: 10 V)",
              min=0.0, max=60.0),
        Param("feedforward", 1.0, "share of the back-EMF velocity feed-forward, 0..1",
              min=0.0, max=1.0),
        Param("limits.v_max", 1.5, "default speed limit, m/s", min=0.01, max=10.0),
        Param("limits.a_max", 2.0, "default acceleration limit, m/s^2", min=0.01, max=50.0),
        Param("limits.omega_max", 6.0, "default turn-rate limit, rad/s", min=0.01, max=50.0),
        Param("limits.alpha_max", 20.0, "turn acceleration limit, rad/s^2", min=0.01,
              max=500.0),
        Param("tolerance.position", 0.03, "REACHED position tolerance, m", min=0.001, max=2.0),
        Param("tolerance.heading", 0.05, "REACHED heading tolerance, rad", min=0.001, max=3.2),
        Param("status_period", 0.1, "MotionStatus at least this often, s", min=0.01, max=10.0),
    )

    def __init__(self, name: str = "control", **kw: Any) -> None:
        super().__init__(name, **kw)
        self._controller = self._make_controller()
        self._goal_msg: MotionGoal | None = None
        self._pending: MotionGoal | None = None
        self._goal_id = 0
        self._pose: tuple[float, float, float] | None = None
        self._order = StampOrder()
        self._last_status: tuple[int, int] | None = None
        self._last_status_t = -math.inf
        self._pub = self.create_publisher(MotorVoltages, "motor_voltages", qos.COMMAND)
        self._status_pub = self.create_publisher(MotionStatus, "motion_status", qos.STATE)
        self.create_subscription(PoseWithCovarianceStamped, "pose", self._on_pose, qos.SENSOR)
        self.create_subscription(MotionGoal, "motion_goal", self._on_goal, qos.LATCHED)

    # -- configuration --------------------------------------------------------------------
    def _make_controller(self) -> OmniController:
        p = self.params
        gains = ControlGains(kp_xy=p["position.kp"], ki_xy=p["position.ki"],
                             kd_xy=p["position.kd"], tau_xy=p["position.tau"],
                             kp_theta=p["heading.kp"], kd_theta=p["heading.kd"],
                             tau_theta=p["heading.tau"], w_max=p["heading.w_max"],
                             feedforward=p["feedforward"])
        return OmniController(robot_params_from(p), gains)

    def _limits(self) -> tuple[GoalLimits, GoalTolerance]:
        p = self.params
        return (GoalLimits(v_max=p["limits.v_max"], a_max=p["limits.a_max"],
                           omega_max=p["limits.omega_max"], alpha_max=p["limits.alpha_max"]),
                GoalTolerance(position=p["tolerance.position"], heading=p["tolerance.heading"]))

    def on_parameters_changed(self, names: list[str]) -> None:
        goal = self._controller.goal
        self._controller = self._make_controller()
        self._controller.set_goal(goal)

    # -- inputs ---------------------------------------------------------------------------
    def _on_goal(self, msg: MotionGoal) -> None:
        """Check the goal now; it starts at the next pose (LINE and STOP need that pose)."""
        try:
            goal_from_msg(msg, *self._limits(), self._pose or (0.0, 0.0, 0.0))
        except ValueError as err:
            self.reject(f"motion goal {msg.goal_id} refused: {err}")
            return
        self._pending = msg

    def _start_pending(self, pose: tuple[float, float, float]) -> None:
        msg, self._pending = self._pending, None
        assert msg is not None
        self._goal_msg = msg
        self._goal_id = msg.goal_id
        self._controller.set_goal(goal_from_msg(msg, *self._limits(), pose))

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        t = stamp_to_sec(msg.header.stamp)
        order = self._order.check(t)
        if order == "stale":
            self.reject("pose stamp not newer than the last")
            return
        if order == "jumped":  # the controller's filters and profile start over, same goal
            self.reject("pose stamps jumped back in time: controller restarted")
            self.on_parameters_changed([])
        p = msg.pose.pose
        pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))
        if msg.header.frame_id != FIELD_FRAME:
            self.reject(f"pose in frame {msg.header.frame_id!r}, not {FIELD_FRAME!r}")
            out = ControlOutput((0.0, 0.0, 0.0), Status.FAULT, None, "pose in a wrong frame")
        elif not (math.isfinite(pose[0]) and math.isfinite(pose[1]) and math.isfinite(pose[2])):
            self.reject("non-finite pose")
            out = ControlOutput((0.0, 0.0, 0.0), Status.FAULT, None, "non-finite pose")
        else:
            self._pose = pose
            if self._pending is not None:
                self._start_pending(pose)
            out = self._controller.step(pose, t)
            if out.status is Status.FAULT:
                self.reject(out.fault)
        cmd = MotorVoltages()  # no arguments: OmniNode's fast constructor (fast_init)
        cmd.voltages = list(out.u)
        cmd.header.stamp = msg.header.stamp
        cmd.header.frame_id = "base_link"
        self._pub.publish(cmd)
        self._publish_status(msg, out, t)

    def _publish_status(self, pose_msg: PoseWithCovarianceStamped, out: ControlOutput,
                        t: float) -> None:
        code = _STATUS[out.status]
        key = (self._goal_id, code)
        if key == self._last_status and t - self._last_status_t < self.params["status_period"]:
            return
        self._last_status, self._last_status_t = key, t
        status = MotionStatus()
        status.goal_id, status.status, status.message = self._goal_id, code, out.fault
        status.header.stamp = pose_msg.header.stamp
        status.header.frame_id = FIELD_FRAME
        ref = out.reference
        if ref is not None and self._pose is not None:
            wp = status.reference  # the new message's own waypoint (t = 0)
            wp.x, wp.y, wp.theta = ref.x, ref.y, ref.theta
            status.heading_error = wrap_angle(ref.theta - self._pose[2])
            goal = self._controller.goal
            if goal is not None:
                end = self._end_point()
                if end is not None:
                    status.distance_to_goal = math.hypot(end[0] - self._pose[0],
                                                         end[1] - self._pose[1])
        self._status_pub.publish(status)

    def _end_point(self) -> tuple[float, float] | None:
        msg = self._goal_msg
        if msg is None or not msg.waypoints:
            return None
        return (msg.waypoints[-1].x, msg.waypoints[-1].y)
