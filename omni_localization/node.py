"""Localization node: odometry and vision observations in, the fused field pose out (5.1-5.5).

Subscribes ``odom`` (``nav_msgs/Odometry``, the robot's odom frame) and ``observations``
(``omni_msgs/VisionObservations``, bearings in base_link). Publishes, once per odometry message
and stamped with it, ``pose`` (``PoseWithCovarianceStamped`` in ``field``, x/y/yaw covariance
filled) and the ``field -> <team>/<robot>/odom`` transform on ``/tf``; after every observation
message, ``local_world`` (``omni_msgs/LocalWorld``: own pose, ball and robots turned into the
field frame, with covariances and confidences, and ``has_ball``: whether a head of the robot's
kicker holds the ball, from the newest ``kicker_state``, ``omni_msgs/KickerState``, which the
simulator or the motor board sends on every change; the team's world model passes it on, so a
team-mate does not charge a ball its own side holds). The pose starts at the ``initial.*``
parameters (a robot knows where it is placed at kick-off).

Per odometry message: the increment since the last one moves the filter
(:mod:`~omni_localization.fusion`); observations stamped up to this stamp are then fused
(:class:`~omni_localization.localizer.VisionLocalizer`: arcs, or the corner flag inside the
hysteresis ring); then the pose goes out.

Lockstep (DESIGN.md "Time"): the observations and the odometry of one tick arrive in either
order. Observations stamped later than the newest odometry wait for their odometry. On the
odometry of a tick at which an image is due (a multiple of ``vision_period`` falls into
``(previous stamp, stamp]``, the rule of :func:`omni_runtime.schedule.frame_due`), the pose is held
until that tick's observations arrive, at most ``vision_wait`` wall seconds; then it goes out
without them (counted as ``vision timeouts``; after three in a row waiting is suspended until an
observation arrives again). Observations older than the newest odometry are fused at once
(latency ignored) if younger than ``max_observation_age``, else refused.

Garbage is refused, counted through :meth:`OmniNode.reject`, and never moves the pose: NaN or
out-of-range bearings, a goal whose left post is not left of its right one or whose centre is
outside its posts, an unknown enum, a flag that would put the robot outside the field plus the
margin, a fix outside the field, non-finite or stale odometry. A fix beyond the Kalman filter's
Mahalanobis gate is refused the same way.
"""

from __future__ import annotations

import bisect
import math
from collections import Counter
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovariance, PoseWithCovarianceStamped, TransformStamped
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
from rclpy.clock import Clock, ClockType
from tf2_msgs.msg import TFMessage

from omni_kinematics.geometry import wrap_angle
from omni_localization.fusion import (
    FUSION_METHODS,
    Fusion,
    MotionNoise,
    make_fusion,
    odometry_increment,
)
from omni_localization.localizer import LocalizerConfig, VisionLocalizer
from omni_localization.noise import DEFAULT_SIGMA_BEARING, AngularNoise, AwgnNoise
from omni_localization.sightings import FLAG_NAMES, Fix, FlagSighting, GoalSighting, Pose, Sightings
from omni_runtime import qos
from omni_runtime.convert import quaternion_to_yaw, set_yaw, yaw_to_quaternion
from omni_runtime.field import FieldGeometry
from omni_runtime.names import FIELD_FRAME, odom_frame, parse_robot_namespace
from omni_runtime.node import OmniNode, StampOrder, stamp_to_sec
from omni_runtime.params import Param, ParameterError, section_params, section_values
from omni_runtime.schedule import frame_due

__all__ = ["LocalizationNode", "sightings_from_msg"]

_GOALS = {GoalObservation.YELLOW: "yellow", GoalObservation.BLUE: "blue"}
_FLAGS: dict[int, str | None] = {
    FlagObservation.FRONT_LEFT: "FRONT_LEFT", FlagObservation.FRONT_RIGHT: "FRONT_RIGHT",
    FlagObservation.BACK_LEFT: "BACK_LEFT", FlagObservation.BACK_RIGHT: "BACK_RIGHT",
    FlagObservation.UNKNOWN: None,
}
assert all(v is None or v in FLAG_NAMES for v in _FLAGS.values())
#: FlagObservation.end (added to the message with the vision node; 0 where it is not there yet)
_ENDS: dict[int, str | None] = {
    int(getattr(FlagObservation, "END_UNKNOWN", 0)): None,
    int(getattr(FlagObservation, "END_BLUE", 1)): "FRONT",
    int(getattr(FlagObservation, "END_YELLOW", 2)): "BACK",
}
_NOT_ESTIMATED = 1e6  # covariance of z, roll, pitch
#: where the 3x3 x/y/yaw covariance goes in the 6x6 (x y z roll pitch yaw), row by row
_COV_INDEX = np.array([6 * a + b for a in (0, 1, 5) for b in (0, 1, 5)])
_COV_TEMPLATE = np.zeros(36)
_COV_TEMPLATE[[14, 21, 28]] = _NOT_ESTIMATED
_SUSPEND_AFTER = 3  # vision timeouts in a row before the node stops waiting
#: the largest odometry motion between two readings taken as motion, m (no robot moves that
#: far in one odometry period); a larger one is an odometry reset or a bad reading
_MAX_ODOMETRY_STEP = 2.0


def sightings_from_msg(msg: VisionObservations) -> tuple[Sightings, list[str]]:
    """The core's sightings of a VisionObservations message, and the reasons of refused parts."""
    goals, flags, refused = [], [], []
    for g in msg.goals:
        name = _GOALS.get(g.goal)
        if name is None:
            refused.append(f"goal enum {g.goal} is not YELLOW (0) or BLUE (1)")
            continue
        goals.append(GoalSighting(name, g.left_bearing, g.right_bearing, g.centre_bearing,
                                  g.distance if g.has_distance else None, bool(g.occluded),
                                  float(g.confidence)))
    for f in msg.flags:
        if f.flag not in _FLAGS:
            refused.append(f"flag enum {f.flag} is not FRONT_LEFT .. BACK_RIGHT (0-3) or "
                           "UNKNOWN (255)")
            continue
        end = _ENDS.get(int(f.end), "?")
        if end == "?":
            refused.append(f"flag end enum {f.end} is not END_UNKNOWN, END_BLUE or END_YELLOW "
                           "(0-2)")
            continue
        flags.append(FlagSighting(_FLAGS[f.flag], f.bearing,
                                  f.distance if f.has_distance else None,
                                  float(f.confidence), end))
    return Sightings(tuple(goals), tuple(flags)), refused


def _ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds (exact, for matching stamps)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


_FIELD_LIMITS: dict[str, tuple[float, float, str]] = {
    "length": (4.0, 40.0, "touch-line length, goal line to goal line, m"),
    "width": (2.0, 30.0, "goal-line length, m"),
    "goal_width": (0.5, 5.0, "inner distance between the goal posts, m"),
    "post_radius": (0.005, 0.5, "goal post radius, m"),
    "flag_offset": (0.01, 2.0, "corner flag distance outside the corner along both lines, m"),
    "margin": (0.01, 5.0, "carpet beyond the lines; a fix farther out is refused, m"),
}


class LocalizationNode(OmniNode):
    """Odometry + observations -> pose, map->odom TF, local world (see module docstring)."""

    PARAMS = (
        Param("initial.x", 0.0, "start pose x in the field frame, m", min=-50.0, max=50.0),
        Param("initial.y", 0.0, "start pose y in the field frame, m", min=-50.0, max=50.0),
        Param("initial.theta", 0.0, "start heading in the field frame, rad",
              min=-2 * math.pi, max=2 * math.pi),
        Param("initial.sigma_xy", 0.1, "start position uncertainty, m", min=1e-4, max=20.0),
        Param("initial.sigma_theta", 0.05, "start heading uncertainty, rad", min=1e-4,
              max=4.0),
        Param("fusion", "ekf", "eq41: the chapter's 0.9/0.1 average; ekf: Kalman filter "
              "with a Mahalanobis gate", choices=FUSION_METHODS),
        Param("weight_vision", 0.1, "eq41: weight of the vision fix (chapter: 0.1)",
              min=0.0, max=1.0),
        Param("noise.sigma_x", 0.05, "AWGN of a vision fix along x (eq. 42-43), m",
              min=1e-4, max=10.0),
        Param("noise.sigma_y", 0.05, "AWGN of a vision fix along y (eq. 42-43), m",
              min=1e-4, max=10.0),
        Param("noise.sigma_theta", 0.03, "noise of a vision fix's heading, rad",
              min=1e-4, max=3.2),
        Param("sensitivity_scaling", True, "add each fix's own covariance (the sensitivity "
              "of 5.2 at its position) to the AWGN"),
        Param("sigma_bearing", DEFAULT_SIGMA_BEARING, "noise of a vision bearing, rad",
              min=1e-5, max=0.5),
        Param("sigma_elevation", DEFAULT_SIGMA_BEARING, "noise of a vision elevation (flag "
              "distance), rad", min=1e-5, max=0.5),
        Param("focus_height", 0.65, "mirror viewpoint height above the carpet, m",
              min=0.1, max=2.0),
        Param("gate", 4.0, "ekf: largest Mahalanobis distance of an accepted fix",
              min=0.5, max=1e3),
        Param("reset_after", 30, "ekf: gated fixes in a row after which the filter restarts "
              "from the fix (0: never)", min=0, max=100000),
        Param("motion.per_metre", 1e-3, "odometry xy variance per metre, m^2/m",
              min=0.0, max=1.0),
        Param("motion.per_radian", 1e-3, "odometry heading variance per radian, rad^2/rad",
              min=0.0, max=1.0),
        Param("motion.xy_per_second", 1e-4, "xy variance per second, m^2/s", min=0.0, max=1.0),
        Param("motion.theta_per_second", 1e-4, "heading variance per second, rad^2/s",
              min=0.0, max=1.0),
        Param("flags.use", True, "use the corner flags inside the ring (5.3)"),
        Param("flags.inner", 3.0, "switch to the flag within this distance of it, m",
              min=0.0, max=20.0),
        Param("flags.outer", 3.5, "back to the arcs beyond this distance, m",
              min=0.01, max=20.0),
        Param("arcs.use_sign", True, "pick the arcs' circles by the angles' signs; false: the "
              "chapter's search over both circles (eq. 34)"),
        Param("arcs.max_spread", 0.5, "arcs' intersections farther apart are no fix, m",
              min=0.001, max=10.0),
        Param("vision_period", 1.0 / 30.0, "image period of the camera, s (0: no schedule)",
              min=0.0, max=10.0),
        Param("vision_wait", 2.0, "wall seconds to hold an image tick's pose for its "
              "observations (0: never wait)", min=0.0, max=10.0),
        Param("max_observation_age", 0.5, "older observations are refused, s",
              min=0.0, max=10.0),
        Param("obstacle_radius", 0.25, "robot radius added to a robot's nearest-point "
              "distance, m", min=0.0, max=1.0),
        Param("publish_tf", True, "publish the field -> odom transform on /tf"),
        Param("odom_frame", "", "odom frame id; empty: <team>/<robot>/odom from the namespace"),
        *section_params("field", FieldGeometry(), _FIELD_LIMITS),
    )

    def __init__(self, name: str = "localization", **kw: Any) -> None:
        super().__init__(name, **kw)
        try:
            self._team, self._robot = parse_robot_namespace(self.get_namespace())
            default_odom = odom_frame(self._team, self._robot)
        except ValueError:
            self._team, self._robot, default_odom = "", "", "odom"
        self._odom_frame = self.params["odom_frame"] or default_odom
        self._kinds = self._object_kinds()
        self._build()
        self._fusion: Fusion | None = None
        self._odom: Pose | None = None
        self._odom_t: float | None = None
        self._order = StampOrder()
        self._restart_pose: Pose | None = None  # the last good estimate, to restart from
        self._odom_ns: int | None = None
        self._velocity = (0.0, 0.0, 0.0)  # field frame
        self._buffer: list[tuple[int, VisionObservations]] = []  # stamped after the odometry
        self._held: Odometry | None = None  # odometry whose pose waits for its observations
        self._timeouts_in_a_row = 0
        self._has_ball = False  # the newest kicker state's: a head holds the ball
        self.fixes: Counter[str] = Counter()
        self.no_fix: Counter[str] = Counter()
        self.vision_timeouts = 0
        self._pose_pub = self.create_publisher(PoseWithCovarianceStamped, "pose", qos.SENSOR)
        self._world_pub = self.create_publisher(LocalWorld, "local_world", qos.STATE)
        self._tf_pub = (self.create_publisher(TFMessage, "/tf", qos.SENSOR)
                        if self.params["publish_tf"] else None)
        self._wait_timer: Any = None
        self._make_wait_timer()
        self.create_subscription(Odometry, "odom", self._on_odom, qos.SENSOR)
        self.create_subscription(VisionObservations, "observations", self._on_observations,
                                 qos.SENSOR)
        self.create_subscription(KickerState, "kicker_state", self._on_kicker, qos.STATE)

    # -- configuration --------------------------------------------------------------------
    def _build(self) -> None:
        """Field, localizer and noise models from the parameters; all or nothing."""
        p = self.params
        try:
            geometry = FieldGeometry.from_mapping(section_values("field", p))
            localizer = VisionLocalizer(geometry, LocalizerConfig(
                sigma_bearing=p["sigma_bearing"], sigma_elevation=p["sigma_elevation"],
                focus_height=p["focus_height"], use_flags=p["flags.use"],
                flag_inner=p["flags.inner"], flag_outer=p["flags.outer"],
                use_sign=p["arcs.use_sign"], max_spread=p["arcs.max_spread"],
                margin=p["field.margin"]))
            awgn = AwgnNoise(p["noise.sigma_x"], p["noise.sigma_y"], p["noise.sigma_theta"])
        except ValueError as err:
            raise ParameterError(f"{self.get_fully_qualified_name()}: {err}") from None
        self.geometry, self.localizer, self.awgn = geometry, localizer, awgn
        g = geometry  # nothing on the carpet is further than its diagonal
        self._reach = math.hypot(g.length + 2.0 * g.margin, g.width + 2.0 * g.margin)
        self.motion = MotionNoise(p["motion.per_metre"], p["motion.per_radian"],
                                  p["motion.xy_per_second"], p["motion.theta_per_second"])
        self.angular = AngularNoise(p["sigma_bearing"], p["sigma_elevation"], p["focus_height"])

    def _make_fusion(self, pose: Pose, cov: np.ndarray | None = None) -> Fusion:
        p = self.params
        sx = p["initial.sigma_xy"] if cov is None else math.sqrt(max(cov[0, 0], cov[1, 1]))
        st = p["initial.sigma_theta"] if cov is None else math.sqrt(cov[2, 2])
        return make_fusion(p["fusion"], pose, motion=self.motion, noise=self.awgn,
                           initial_sigma_xy=sx, initial_sigma_theta=st, gate=p["gate"],
                           reset_after=p["reset_after"], weight_vision=p["weight_vision"],
                           use_fix_covariance=p["sensitivity_scaling"])

    def _make_wait_timer(self) -> None:
        if self._wait_timer is not None:
            self.destroy_timer(self._wait_timer)
            self._wait_timer = None
        if self.params["vision_wait"] > 0.0:
            self._wait_timer = self.create_timer(
                self.params["vision_wait"], self._on_wait_timeout,
                clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._wait_timer.cancel()

    def on_parameters_changed(self, names: list[str]) -> None:
        try:
            self._build()
        except ParameterError as err:  # a combination no single range catches (inner >= outer)
            self.get_logger().error(f"parameters {names} not applied, the previous settings "
                                    f"stay: {err}")
            return
        if "vision_wait" in names:
            self._make_wait_timer()
        if self._fusion is not None:  # a new filter from the current estimate
            self._fusion = self._make_fusion(self._fusion.pose, self._fusion.covariance)

    def diagnostic_values(self) -> dict[str, str]:
        out = {f"fixes: {k}": str(v) for k, v in sorted(self.fixes.items())}
        out.update({f"no fix: {k}": str(v) for k, v in sorted(self.no_fix.items())})
        out["vision timeouts"] = str(self.vision_timeouts)
        if self._fusion is not None:
            out["gated fixes"] = str(self._fusion.rejected)
            out["filter restarts"] = str(self._fusion.resets)
        out["flag mode"] = str(self.localizer.flag_mode)
        return out

    # -- odometry -------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))
        if not (math.isfinite(pose[0]) and math.isfinite(pose[1]) and math.isfinite(pose[2])):
            self.reject("non-finite odometry pose")
            return
        t = stamp_to_sec(msg.header.stamp)
        order = self._order.check(t)
        if order == "stale":
            self.reject("odometry stamp not newer than the last")
            return
        if order == "jumped":  # a restarted simulator or replay: a new filter from here
            self.reject("odometry stamps jumped back in time: filter restarted")
            self._restart_filter()
        if self._held is not None:  # the next tick came first (realtime): give up waiting
            self._timeout()
        t_prev, self._odom_t, self._odom_ns = self._odom_t, t, _ns(msg.header.stamp)
        if self._fusion is None or self._odom is None:
            ip = self.params
            self._fusion = self._make_fusion(self._restart_pose or (
                ip["initial.x"], ip["initial.y"], wrap_angle(ip["initial.theta"])))
        else:
            step = odometry_increment(self._odom, pose)
            if math.hypot(step[0], step[1]) <= _MAX_ODOMETRY_STEP:
                self._fusion.predict(step, t - (t_prev or t))
            else:  # an odometry reset or a bad reading: re-latched, not moved
                self.reject(f"odometry moved {math.hypot(step[0], step[1]):.3g} m in one "
                            f"reading (more than {_MAX_ODOMETRY_STEP} m): re-latched")
        self._odom = pose
        tw = msg.twist.twist
        th = self._fusion.pose[2]
        c, s = math.cos(th), math.sin(th)
        vx, vy, omega = tw.linear.x, tw.linear.y, tw.angular.z
        if math.isfinite(vx) and math.isfinite(vy) and math.isfinite(omega):
            self._velocity = (c * vx - s * vy, s * vx + c * vy, omega)
        fused_now = self._fuse_buffered(self._odom_ns)
        if (not fused_now and self._wait_timer is not None
                and self._timeouts_in_a_row < _SUSPEND_AFTER
                and frame_due(t, t_prev, self.params["vision_period"])):
            self._held = msg
            self._wait_timer.reset()
            return
        self._publish_pose(msg)

    def _restart_filter(self, *, keep_pose: bool = False) -> None:
        """Forget the odometry stream and what waits on it; the filter starts again from its
        last estimate (``keep_pose``: the last good one; or the initial pose) at the next
        odometry."""
        if self._fusion is not None and not keep_pose:
            self._restart_pose = self._fusion.pose
        self._fusion, self._odom, self._odom_t, self._odom_ns = None, None, None, None
        self._buffer.clear()
        self._held = None

    def _fuse_buffered(self, upto: int) -> bool:
        """Fuse the buffered observations stamped up to ``upto``; True if one is stamped so."""
        exact = False
        while self._buffer and self._buffer[0][0] <= upto:
            stamp, obs = self._buffer.pop(0)
            exact = exact or stamp == upto
            self._fuse(obs)
        return exact

    def _on_wait_timeout(self) -> None:
        if self._held is not None:
            self._timeout()

    def _timeout(self) -> None:
        held, self._held = self._held, None
        if self._wait_timer is not None:
            self._wait_timer.cancel()
        self.vision_timeouts += 1
        self._timeouts_in_a_row += 1
        if self._timeouts_in_a_row == _SUSPEND_AFTER:
            self.get_logger().warning(
                f"no observations within vision_wait = {self.params['vision_wait']} s for "
                f"{_SUSPEND_AFTER} image ticks: not waiting until observations arrive again")
        assert held is not None
        self._publish_pose(held)

    # -- observations ---------------------------------------------------------------------
    def _on_observations(self, msg: VisionObservations) -> None:
        stamp = _ns(msg.header.stamp)
        self._timeouts_in_a_row = 0
        if self._held is not None and stamp == _ns(self._held.header.stamp):
            held, self._held = self._held, None
            if self._wait_timer is not None:
                self._wait_timer.cancel()
            self._fuse(msg)
            self._publish_pose(held)
            return
        if self._odom_ns is None or stamp > self._odom_ns:
            bisect.insort(self._buffer, (stamp, msg), key=lambda e: e[0])
            if len(self._buffer) > 30:
                self._buffer.pop(0)
                self.reject("observations buffered too long without odometry: oldest dropped")
            return
        age = (self._odom_ns - stamp) * 1e-9
        if age > self.params["max_observation_age"]:
            self.reject(f"observations {age:.3f} s older than the odometry (max_observation_age "
                        f"{self.params['max_observation_age']} s)")
            return
        self._fuse(msg)

    def _sightings(self, msg: VisionObservations) -> Sightings:
        sightings, refused = sightings_from_msg(msg)
        for reason in refused:
            self.reject(reason)
        return sightings

    def _fuse(self, msg: VisionObservations) -> None:
        """One image: screen, fix, fuse; then the local world."""
        if self._fusion is None:
            return
        memory = self._fusion.pose
        sightings, refused = self.localizer.screen(self._sightings(msg), memory)
        for reason in refused:
            self.reject(reason)
        fix = self.localizer.fix(sightings, memory)
        if isinstance(fix, Fix):
            if self._fusion.update(fix):
                self.fixes[fix.method] += 1
            else:
                self.reject(f"{fix.method} fix ({fix.x:.2f}, {fix.y:.2f}) beyond the gate")
        elif fix.garbage:
            self.reject(fix.reason)
        else:
            self.no_fix[fix.reason] += 1
        self._publish_world(msg)

    # -- outputs --------------------------------------------------------------------------
    @staticmethod
    def _fill_pose(out: PoseWithCovariance, pose: Pose, P: np.ndarray) -> None:
        """The estimate into a message's (new, unpublished) pose: x, y, yaw and their
        covariance; z, roll, pitch marked not estimated. Filled in place: a message's
        constructor builds its sub-messages anyway, a second one would be built for nothing."""
        cov = _COV_TEMPLATE.copy()  # zeros and the not-estimated diagonal
        cov[_COV_INDEX] = P.ravel()  # one numpy assignment, not nine element copies
        out.covariance = cov
        out.pose.position.x, out.pose.position.y = pose[0], pose[1]
        set_yaw(out.pose.orientation, pose[2])

    def _estimate(self) -> tuple[Pose, np.ndarray] | None:
        """The estimate and its covariance when they are finite; else (a filter driven to
        overflow by hostile input) it restarts from the last good pose and gives None."""
        assert self._fusion is not None
        pose, P = self._fusion.pose, self._fusion.covariance
        if (math.isfinite(pose[0]) and math.isfinite(pose[1]) and math.isfinite(pose[2])
                and bool(np.isfinite(P).all())):
            self._restart_pose = pose
            return pose, P
        self.reject("non-finite estimate: filter restarted from the last good pose")
        self._restart_filter(keep_pose=True)
        return None

    def _publish_pose(self, odom: Odometry) -> None:
        assert self._fusion is not None and self._odom is not None
        estimate = self._estimate()
        if estimate is None:
            return
        msg = PoseWithCovarianceStamped()
        self._fill_pose(msg.pose, *estimate)
        msg.header.stamp = odom.header.stamp
        msg.header.frame_id = FIELD_FRAME
        self._pose_pub.publish(msg)
        if self._tf_pub is not None:
            x, y, th = estimate[0]
            ox, oy, oth = self._odom
            yaw = wrap_angle(th - oth)  # field <- odom: T_field_base * T_odom_base^-1
            c, s = math.cos(yaw), math.sin(yaw)
            tf = TransformStamped()
            tf.header = msg.header
            tf.child_frame_id = self._odom_frame
            tf.transform.translation.x = x - (c * ox - s * oy)
            tf.transform.translation.y = y - (s * ox + c * oy)
            tf.transform.rotation = yaw_to_quaternion(yaw)
            tf_msg = TFMessage()
            tf_msg.transforms = [tf]
            self._tf_pub.publish(tf_msg)

    @staticmethod
    def _pose_confidence(P: np.ndarray) -> float:
        sigma = math.sqrt(max(0.0, P[0, 0] + P[1, 1]))
        return 1.0 / (1.0 + sigma / 0.2)  # 0.5 at 0.2 m

    def _on_kicker(self, msg: KickerState) -> None:
        head = msg.ball_head
        if head != KickerState.NO_HEAD and head > 2:
            self.reject(f"kicker state with ball_head {head}: not 0, 1, 2 or NO_HEAD (255)")
            return
        self._has_ball = head != KickerState.NO_HEAD

    def _publish_world(self, obs: VisionObservations) -> None:
        estimate = self._estimate()
        if estimate is None:
            return
        (x, y, th), P = estimate
        conf = self._pose_confidence(P)
        out = LocalWorld()  # no arguments: OmniNode's fast constructor (fast_init)
        out.team, out.robot, out.pose_confidence = self._team, self._robot, float(conf)
        out.has_ball = self._has_ball
        self._fill_pose(out.pose, *estimate)
        out.header.stamp = obs.header.stamp
        out.header.frame_id = FIELD_FRAME
        out.velocity.linear.x, out.velocity.linear.y = self._velocity[:2]
        out.velocity.angular.z = self._velocity[2]
        ball: WorldObject | None = None
        reach, kinds, radius = self._reach, self._kinds, self.params["obstacle_radius"]
        ball_z = self.geometry.ball_radius
        (p00, p01), (p10, p11) = P[:2, :2].tolist()
        sigma_th = math.hypot(self.angular.sigma_bearing, math.sqrt(max(0.0, P[2, 2])))
        isfinite, stamp = math.isfinite, obs.header.stamp
        for o in obs.objects:
            if not o.has_distance:
                continue
            bearing, dist = o.bearing, o.distance
            if not (isfinite(bearing) and isfinite(dist) and abs(bearing) <= math.pi + 1e-9
                    and 0.0 <= dist <= reach):
                self.reject("object with a non-finite or impossible bearing or distance")
                continue
            kind = kinds.get(o.kind)
            if kind is None:
                self.reject(f"object kind {o.kind} is not BALL .. OBSTACLE (0-3)")
                continue
            is_ball = kind == WorldObject.BALL
            d = dist + (0.0 if is_ball else radius)
            a = th + bearing
            ux, uy = math.cos(a), math.sin(a)
            px, py = x + d * ux, y + d * uy
            sr = self.angular.distance_sigma(dist)
            st = d * sigma_th
            # sr^2 u u^T + st^2 v v^T + P_xy, v = u turned by 90 deg (range and bearing noise),
            # element by element: the same floating-point operations as numpy's outer products
            a, b = sr * sr, st * st
            vx, vy = -uy, ux
            cov = [a * (ux * ux) + b * (vx * vx) + p00, a * (ux * uy) + b * (vx * vy) + p01,
                   a * (uy * ux) + b * (vy * vx) + p10, a * (uy * uy) + b * (vy * vy) + p11]
            if not (isfinite(px) and isfinite(py) and isfinite(cov[0]) and isfinite(cov[1])
                    and isfinite(cov[2]) and isfinite(cov[3])):
                self.reject("object sighting with a non-finite position or covariance")
                continue
            w = WorldObject()
            w.kind, w.last_seen, w.covariance = kind, stamp, cov
            w.confidence = float(max(0.0, min(1.0, o.confidence)) * conf)
            w.position.x, w.position.y = px, py
            w.position.z = ball_z if is_ball else 0.0
            if is_ball:
                if ball is None or w.confidence > ball.confidence:
                    ball = w
            else:
                out.obstacles.append(w)
        if ball is not None:
            out.ball, out.ball_visible = ball, True
        self._world_pub.publish(out)

    def _object_kinds(self) -> dict[int, int]:
        """ObjectObservation kind -> WorldObject kind; the robots' colours by this node's team
        (UNKNOWN outside a team namespace)."""
        def robot(colour: str) -> int:
            if not self._team:
                return WorldObject.UNKNOWN
            return WorldObject.TEAMMATE if colour == self._team else WorldObject.OPPONENT
        return {ObjectObservation.BALL: WorldObject.BALL,
                ObjectObservation.OBSTACLE: WorldObject.UNKNOWN,
                ObjectObservation.ROBOT_CYAN: robot("cyan"),
                ObjectObservation.ROBOT_MAGENTA: robot("magenta")}
