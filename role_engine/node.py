"""Role Engine node, one per robot: the assigned role in, motion goals and kick requests out.

Subscribes the team's ``/<team>/role_assignment`` (latched) and ``/<team>/team_world_model``, the
robot's own ``pose``, ``kicker_state`` and ``motion_status``, and ``/referee/state`` (which goal
is the opponent's). On every team world model (30 Hz, on the vision schedule) it ticks the
:class:`~role_engine.engine.RoleEngine` with the newest of its other inputs, and publishes the
behaviour's body goal as ``motion_goal`` (latched; only when it changes by more than
``replan_distance`` or ``replan_heading``, since each new goal restarts the controller's
profile), its kicks as ``kick_request`` (and, on the first tick whose behaviour wants no kick
after one that did, a request of mode CANCEL, so the kicker does not fire the old one later),
and ``role_status`` when role, behaviour or result change.

Not exact in a multi-process lockstep match (a departure from DESIGN.md "Time", which asks the same
match message for message): the team world model comes from another process, and the simulator
does not wait for it, so which tick's pose, kicker and motion status this node holds when it comes,
and the tick at which control starts the goal, depend on the host's timing (README, "sim_bridge").
Exact would take a stamp rule at both ends: here the inputs stamped as the team world model, and
in control a goal started a fixed number of ticks after that stamp, control waiting at that tick
for this node's word on it (a new goal, or none).
"""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import (
    KickerState,
    KickRequest,
    MotionGoal,
    MotionStatus,
    RefereeState,
    Role,
    RoleAssignment,
    RoleStatus,
    TeamWorldModel,
    Waypoint,
)

from omni_control.goals import Limits
from omni_kinematics.geometry import wrap_angle
from omni_runtime import cdr, qos
from omni_runtime.convert import quaternion_to_yaw
from omni_runtime.field import FieldGeometry
from omni_runtime.names import FIELD_FRAME, parse_robot_namespace
from omni_runtime.node import OmniNode, all_finite, stamp_to_sec
from omni_runtime.params import Param, ParameterError
from role_engine.behaviours import Kick, Motion, Result, View
from role_engine.engine import ROLE_NAMES, RoleEngine, RoleParams
from role_engine.trajectory import Box, Planner

__all__ = ["RoleEngineNode", "motion_goal_msg"]

_RESULT = {Result.RUNNING: RoleStatus.RUNNING, Result.SUCCESS: RoleStatus.SUCCESS,
           Result.FAILURE: RoleStatus.FAILURE}


def motion_goal_msg(motion: Motion, goal_id: int) -> MotionGoal:
    """The ``omni_msgs/MotionGoal`` of a behaviour's :class:`Motion`."""
    msg = MotionGoal(goal_id=goal_id, max_speed=float(motion.max_speed),
                     max_omega=float(motion.max_omega),
                     position_tolerance=float(motion.tolerance))
    msg.header.frame_id = FIELD_FRAME
    if motion.kind == "stop" or not motion.waypoints:
        msg.type = MotionGoal.STOP
        msg.heading_mode = MotionGoal.HEADING_HOLD
        return msg
    msg.type = MotionGoal.PATH if motion.kind == "path" and len(motion.waypoints) > 1 \
        else MotionGoal.POINT
    points = motion.waypoints if msg.type == MotionGoal.PATH else motion.waypoints[-1:]
    msg.waypoints = [Waypoint(x=float(x), y=float(y)) for x, y in points]
    if motion.heading is not None:
        msg.heading_mode = MotionGoal.HEADING_FIXED
        msg.heading = float(motion.heading)
    else:
        msg.heading_mode = MotionGoal.HEADING_HOLD
    return msg


class RoleEngineNode(OmniNode):
    """Role -> behaviours -> motion goals and kicks (see module docstring)."""

    PARAMS = (
        Param("heads", 3, "kicker heads the behaviours may use: 3, or 1 (the front only)",
              min=1, max=3),
        Param("replan_distance", 0.25, "a new motion goal only when its target moved this far, m",
              min=0.0, max=5.0),
        Param("replan_heading", 0.15, "... or its heading by this much, rad", min=0.0, max=3.2),
        Param("kick_resend", 0.5, "resend an unanswered kick request after this, s",
              min=0.05, max=10.0),
    )

    def __init__(self, name: str = "role_engine", **kw: Any) -> None:
        super().__init__(name, **kw)
        if self.params["heads"] == 2:
            raise ParameterError(f"{self.get_fully_qualified_name()}: parameter 'heads': value 2 "
                                 "is not allowed; allowed: 1 or 3")
        self.team, self.robot = parse_robot_namespace(self.get_namespace())
        self.engine = RoleEngine(planner=Planner(Limits(v_max=1.5, a_max=2.0),
                                                 Box.field(FieldGeometry(), 0.5)))
        self.field = FieldGeometry()
        self._pose: tuple[float, float, float] | None = None
        self._kicker: KickerState | None = None
        self._reached = False
        self._attack_sign = 1.0 if self.team == "cyan" else -1.0
        self._sequence = 0
        self._goal_id = 0
        self._last_motion: Motion | None = None
        self._kick_id = 0
        self._last_kick: tuple[Kick, float] | None = None
        self._status: tuple[int, str, int] | None = None
        team = f"/{self.team}"
        self._goal_pub = self.create_publisher(MotionGoal, "motion_goal", qos.LATCHED)
        self._kick_pub = self.create_publisher(KickRequest, "kick_request", qos.COMMAND)
        self._status_pub = self.create_publisher(RoleStatus, "role_status", qos.STATE)
        self.create_subscription(RoleAssignment, f"{team}/role_assignment", self._on_roles,
                                 qos.LATCHED)
        # raw: read by omni_runtime.cdr (rclpy's TeamWorldModel costs over twice as much);
        # polled: taken in the next round the 100 Hz loop runs, not waking the process
        self.create_subscription(TeamWorldModel, f"{team}/team_world_model", self._on_world,
                                 qos.STATE, raw=True, local_messages=True, polled=True)
        self.create_subscription(PoseWithCovarianceStamped, "pose", self._on_pose, qos.SENSOR)
        self.create_subscription(KickerState, "kicker_state", self._on_kicker, qos.STATE)
        self.create_subscription(MotionStatus, "motion_status", self._on_status, qos.STATE)
        self.create_subscription(RefereeState, "/referee/state", self._on_referee, qos.LATCHED)

    # -- inputs -----------------------------------------------------------------------------
    def _on_roles(self, msg: RoleAssignment) -> None:
        if msg.team != self.team:
            self.reject(f"role assignment for team {msg.team!r}")
            return
        for entry in msg.assignments:
            if entry.robot != self.robot:
                continue
            p = entry.parameters
            if entry.role.id not in ROLE_NAMES or not all_finite(
                    [p.shooting_distance, p.home_x, p.home_y, p.max_speed]):
                self.reject(f"role {entry.role.id} with non-finite or unknown parameters")
                return
            home = (p.home_x, p.home_y) if (p.home_x or p.home_y) else None
            self._sequence = msg.sequence
            self.engine.assign(entry.role.id, RoleParams(
                shooting_distance=p.shooting_distance or 3.0, home=home,
                pass_target=p.pass_target, max_speed=p.max_speed))

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose
        pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))
        if msg.header.frame_id != FIELD_FRAME or not all_finite(pose):
            self.reject("pose not finite or not in the field frame")
            return
        self._pose = pose

    def _on_kicker(self, msg: KickerState) -> None:
        self._kicker = msg

    def _on_status(self, msg: MotionStatus) -> None:
        self._reached = msg.goal_id == self._goal_id and msg.status == MotionStatus.REACHED

    def _on_referee(self, msg: RefereeState) -> None:
        cyan_attacks_plus_x = bool(msg.cyan_defends_negative_x)
        self._attack_sign = 1.0 if (self.team == "cyan") == cyan_attacks_plus_x else -1.0

    # -- the tick ---------------------------------------------------------------------------
    def _on_world(self, data: bytes | TeamWorldModel) -> None:
        if self._pose is None:
            return
        try:
            msg = cdr.team_world_model(data)
        except cdr.CdrError as err:
            self.reject(f"team world model that does not decode: {err}")
            return
        t = stamp_to_sec(msg.header.stamp)
        ball = (msg.ball.position.x, msg.ball.position.y) if msg.ball_known else None
        if ball is not None and not all_finite(ball):
            self.reject("team world model with a non-finite ball")
            return
        k = self._kicker
        view = View(
            t=t, pose=self._pose, field=self.field, attack_sign=self._attack_sign, ball=ball,
            ball_velocity=(msg.ball.velocity.x, msg.ball.velocity.y),
            has_ball=k is not None and k.ball_head != KickerState.NO_HEAD,
            ball_head=k.ball_head if k is not None and k.ball_head != KickerState.NO_HEAD
            else None,
            teammates={r.name: (r.x, r.y) for r in msg.robots
                       if r.active and r.name != self.robot},
            mate_with_ball=next((r.name for r in msg.robots
                                 if r.active and r.has_ball and r.name != self.robot), None),
            velocity=next(((r.vx, r.vy, r.omega) for r in msg.robots
                           if r.name == self.robot and all_finite((r.vx, r.vy, r.omega))),
                          (0.0, 0.0, 0.0)),
            opponents=tuple((o.position.x, o.position.y) for o in msg.opponents),
            motion_reached=self._reached, kicks=k.kicks if k is not None else 0,
            heads=self.params["heads"])
        action = self.engine.tick(view)
        if action.motion is not None and self._changed(action.motion):
            self._goal_id += 1
            self._last_motion = action.motion
            goal = motion_goal_msg(action.motion, self._goal_id)
            goal.header.stamp = msg.header.stamp
            self._goal_pub.publish(goal)
        if action.kick is not None:
            self._request_kick(action.kick, t, msg)
        elif self._last_kick is not None:  # the behaviour no longer wants its kick
            self._last_kick = None
            self._send_kick(KickRequest(mode=KickRequest.CANCEL), msg)
        self._publish_status(msg)

    def _changed(self, motion: Motion) -> bool:
        last = self._last_motion
        if last is None or last.kind != motion.kind or len(last.waypoints) != len(motion.waypoints):
            return True
        if last.waypoints and motion.waypoints:
            a, b = last.waypoints[-1], motion.waypoints[-1]
            if math.hypot(a[0] - b[0], a[1] - b[1]) > self.params["replan_distance"]:
                return True
        if (last.heading is None) != (motion.heading is None):
            return True
        if last.heading is not None and motion.heading is not None and abs(
                wrap_angle(last.heading - motion.heading)) > self.params["replan_heading"]:
            return True
        return last.max_speed != motion.max_speed

    def _request_kick(self, kick: Kick, t: float, world: TeamWorldModel) -> None:
        last = self._last_kick
        if last is not None and abs(wrap_angle(last[0].direction - kick.direction)) < 0.05 \
                and t - last[1] < self.params["kick_resend"]:
            return
        self._last_kick = (kick, t)
        self._send_kick(KickRequest(
            direction=float(kick.direction), power=float(kick.power),
            mode=KickRequest.PASS if kick.mode == "pass" else KickRequest.KICK), world)

    def _send_kick(self, req: KickRequest, world: TeamWorldModel) -> None:
        """Publish ``req`` under the next request id, stamped as ``world``, in the field frame."""
        self._kick_id += 1
        req.request_id = self._kick_id
        req.header.stamp = world.header.stamp
        req.header.frame_id = FIELD_FRAME
        self._kick_pub.publish(req)

    def _publish_status(self, world: TeamWorldModel) -> None:
        key = (self.engine.role, self.engine.behaviour_name, _RESULT[self.engine.result])
        if key == self._status:
            return
        self._status = key
        msg = RoleStatus(robot=self.robot, role=Role(id=self.engine.role),
                         assignment_sequence=self._sequence, behaviour=key[1],
                         behaviour_result=key[2])
        msg.header.stamp = world.header.stamp
        msg.header.frame_id = FIELD_FRAME
        self._status_pub.publish(msg)
