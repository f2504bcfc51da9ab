"""World-model node: every robot's local world in, the team world model out (chapter 7.1).

One per team, in namespace ``/<team>``. Subscribes ``/<team>/<robot>/local_world``
(``omni_msgs/LocalWorld``, STATE QoS) for each robot of the ``robots`` parameter; publishes
``/<team>/team_world_model`` (``omni_msgs/TeamWorldModel``, frame ``field``, STATE QoS), built by
:class:`~world_model.fusion.WorldModelConstructor`.

Lockstep (DESIGN.md "Time"): the model goes out on the vision schedule, never on a timer. The
model for stamp t is fused and published, stamped t, as soon as every awaited robot (active, or
at the start not yet heard from: :meth:`WorldModelConstructor.awaited`) has reported for t; or,
if one is missing, when any robot's report with a newer stamp arrives, with what came for t. A
report for a stamp already published (a late one) is fused into the next model. So the same
reports in the same order give the same models, message for message.

Garbage is refused and counted through :meth:`OmniNode.reject` and never reaches the model: a
non-finite number, a confidence outside [0, 1], an unknown object kind, a team other than this
node's, a robot not in ``robots`` or not the one of the topic, a frame other than ``field``, a
stamp not newer than that robot's last. What the fusion rules filter (speed gate, distance,
teammates, duplicates) is counted on ``/diagnostics`` too, as ``filtered: ...``.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from omni_msgs.msg import LocalWorld, RobotState, TeamWorldModel, WorldObject

from omni_runtime import cdr, qos
from omni_runtime.convert import quaternion_to_yaw
from omni_runtime.names import FIELD_FRAME, ROBOTS, TEAMS, robot_namespace, team_namespace
from omni_runtime.node import OmniNode, StampOrder, sec_to_stamp, stamp_to_sec
from omni_runtime.params import Param, ParameterError
from world_model.fusion import (
    ObjectEstimate,
    ObjectKind,
    Report,
    ReportError,
    Sighting,
    TeamModel,
    TrackParams,
    WorldModelConstructor,
    WorldModelParams,
)

__all__ = ["WorldModelNode", "model_to_msg", "params_from", "report_from_msg"]

_POSE_INDEX = (0, 1, 5)  # x, y, yaw in the 6x6 (x y z roll pitch yaw) of PoseWithCovariance

_TRACK_PARAMS: dict[str, tuple[float, float, str]] = {
    "max_speed": (0.1, 100.0, "extreme speed; a sighting implying more is refused, m/s"),
    "accel_noise": (1e-4, 1e4, "white-acceleration density of the Kalman filter, m^2/s^3"),
    "decay_time": (0.01, 100.0, "confidence falls by 1/e per this time unseen, s"),
    "separation": (0.0, 10.0, "two such objects are never nearer: nearer tracks merge, m"),
    "initial_speed_sigma": (0.01, 100.0, "velocity standard deviation of a new track, m/s"),
}


def _ns(stamp: TimeMsg) -> int:
    """A stamp as integer nanoseconds (exact, for matching stamps)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _sighting(o: WorldObject, what: str) -> Sighting:
    try:
        kind = ObjectKind(int(o.kind))
    except ValueError:
        raise ReportError(f"{what} has kind {o.kind}; allowed: BALL (0), TEAMMATE (1), "
                          "OPPONENT (2), UNKNOWN (3)") from None
    p = o.position
    return Sighting(kind=kind, x=float(p.x), y=float(p.y),
                    covariance=tuple(map(float, o.covariance)),  # type: ignore[arg-type]
                    confidence=float(o.confidence), z=float(p.z))


def report_from_msg(msg: LocalWorld) -> Report:
    """The core's :class:`Report` of a LocalWorld; :class:`ReportError` for an unknown kind."""
    pose = msg.pose.pose
    cov = msg.pose.covariance
    q = pose.orientation
    yaw = (quaternion_to_yaw(q) if all(map(math.isfinite, (q.x, q.y, q.z, q.w)))
           else math.nan)
    return Report(
        team=msg.team, robot=msg.robot, stamp=stamp_to_sec(msg.header.stamp),
        frame_id=msg.header.frame_id,
        x=float(pose.position.x), y=float(pose.position.y), theta=yaw,
        pose_covariance=tuple(float(cov[6 * a + b]) for a in _POSE_INDEX for b in _POSE_INDEX),
        vx=float(msg.velocity.linear.x), vy=float(msg.velocity.linear.y),
        omega=float(msg.velocity.angular.z), pose_confidence=float(msg.pose_confidence),
        ball=_sighting(msg.ball, f"ball of {msg.robot}") if msg.ball_visible else None,
        obstacles=tuple(_sighting(o, f"obstacle {i} of {msg.robot}")
                        for i, o in enumerate(msg.obstacles)),
        has_ball=bool(msg.has_ball))


def _object(e: ObjectEstimate) -> WorldObject:
    out = WorldObject(kind=int(e.kind), id=e.id, covariance=list(e.covariance),
                      confidence=float(e.confidence), last_seen=sec_to_stamp(e.last_seen))
    out.position.x, out.position.y, out.position.z = e.x, e.y, e.z
    out.velocity.x, out.velocity.y = e.vx, e.vy
    return out


def model_to_msg(model: TeamModel, stamp: TimeMsg) -> TeamWorldModel:
    """The TeamWorldModel message of ``model``, stamped ``stamp`` in the field frame."""
    out = TeamWorldModel(team=model.team, ball_known=model.ball_known,
                         possession=int(model.possession))
    out.header.stamp = stamp
    out.header.frame_id = FIELD_FRAME
    out.robots = [RobotState(
        name=r.name, x=r.x, y=r.y, theta=r.theta, vx=r.vx, vy=r.vy, omega=r.omega,
        confidence=float(r.confidence), active=r.active, has_ball=r.has_ball,
        last_report=TimeMsg() if r.last_report is None else sec_to_stamp(r.last_report))
        for r in model.robots]
    out.ball = (_object(model.ball) if model.ball is not None
                else WorldObject(kind=WorldObject.BALL))
    out.opponents = [_object(o) for o in model.opponents]
    return out


def params_from(p: dict[str, Any]) -> WorldModelParams:
    """The core's thresholds from the node's parameters; ValueError if they do not fit."""
    top = {f: p[f] for f in _TOP}
    return WorldModelParams(
        **top,
        ball=TrackParams(**{k: p[f"ball.{k}"] for k in _TRACK_PARAMS}),
        opponent=TrackParams(**{k: p[f"opponent.{k}"] for k in _TRACK_PARAMS}))


_D = WorldModelParams()
_TOP_PARAMS = (
    Param("max_sighting_distance", _D.max_sighting_distance, "sightings farther from the "
          "robot that saw them are ignored (7.1), m", min=0.1, max=50.0),
    Param("sigma_base", _D.sigma_base, "least sighting noise at distance 0, m",
          min=0.0, max=5.0),
    Param("sigma_per_metre", _D.sigma_per_metre, "growth of that floor per metre from the "
          "robot (closer objects more accurate, 7.1), m/m", min=0.0, max=5.0),
    Param("min_sighting_confidence", _D.min_sighting_confidence, "less confident sightings "
          "are ignored", min=0.0, max=1.0),
    Param("gate_chi2", _D.gate_chi2, "association gate, squared Mahalanobis distance",
          min=0.1, max=1e4),
    Param("maneuver_chi2", _D.maneuver_chi2, "a fused innovation beyond this opens the "
          "velocity (a kick), squared Mahalanobis distance", min=0.1, max=1e4),
    Param("speed_gate_sigmas", _D.speed_gate_sigmas, "noise allowance of the speed gate, "
          "standard deviations", min=0.0, max=10.0),
    Param("confidence_gain", _D.confidence_gain, "share of the way to 1 a sighting moves a "
          "track's confidence", min=0.01, max=1.0),
    Param("confirm_confidence", _D.confirm_confidence, "tracks are published from this "
          "confidence on", min=0.01, max=1.0),
    Param("delete_confidence", _D.delete_confidence, "tracks are deleted below this "
          "confidence (< confirm_confidence)", min=0.0, max=1.0),
    Param("ball_switch_margin", _D.ball_switch_margin, "another ball track replaces the "
          "ball only this much more confident", min=0.0, max=1.0),
    Param("ball_switch_after", _D.ball_switch_after, "... or seen while the ball went unseen "
          "this long, s", min=0.0, max=10.0),
    Param("teammate_radius", _D.teammate_radius, "an obstacle this near a teammate's "
          "reported pose is that teammate, m", min=0.0, max=5.0),
    Param("teammate_max_radius", _D.teammate_max_radius, "... or this near and inside the "
          "gate of both covariances, m (>= teammate_radius)", min=0.0, max=5.0),
    Param("age_out", _D.age_out, "a robot silent for longer is inactive, s",
          min=0.01, max=60.0),
    Param("robot_decay_time", _D.robot_decay_time, "a robot's confidence falls by 1/e per "
          "this time since its report, s", min=0.01, max=60.0),
    Param("possession_enter", _D.possession_enter, "a side is near the ball within this "
          "centre distance, m", min=0.01, max=10.0),
    Param("possession_exit", _D.possession_exit, "... and stays near until farther than "
          "this, m (> possession_enter)", min=0.01, max=10.0),
    Param("max_tracks", _D.max_tracks, "most tracks per kind (ball candidates, opponents)",
          min=1, max=1000),
)
_TOP = tuple(s.name for s in _TOP_PARAMS)


class WorldModelNode(OmniNode):
    """Local worlds of a team -> team world model (see module docstring)."""

    PARAMS = (
        Param("team", "", "team of this world model; empty: from the namespace /<team>",
              choices=("", *TEAMS), read_only=True),
        Param("robots", list(ROBOTS), "robots whose local worlds are fused", read_only=True),
        *_TOP_PARAMS,
        *(Param(f"{kind}.{k}", float(getattr(getattr(_D, kind), k)), f"{kind}: {d}",
                min=lo, max=hi)
          for kind in ("ball", "opponent") for k, (lo, hi, d) in _TRACK_PARAMS.items()),
    )

    def __init__(self, name: str = "world_model", **kw: Any) -> None:
        super().__init__(name, **kw)
        fqn = self.get_fully_qualified_name()
        parts = [s for s in self.get_namespace().split("/") if s]
        ns_team = parts[0] if len(parts) == 1 and parts[0] in TEAMS else ""
        team = self.params["team"] or ns_team
        if not team:
            raise ParameterError(f"{fqn}: parameter 'team' is empty and the namespace "
                                 f"{self.get_namespace()!r} is not /cyan or /magenta; set one")
        if ns_team and team != ns_team:
            raise ParameterError(f"{fqn}: parameter 'team' = {team!r} but the namespace is "
                                 f"/{ns_team}; they must agree")
        robots = list(self.params["robots"])
        try:
            topics = [f"{robot_namespace(team, r)}/local_world" for r in robots]
            self.core = WorldModelConstructor(team, robots, params_from(self.params))
        except ValueError as err:
            raise ParameterError(f"{fqn}: {err}") from None
        self.team = team
        self._orders = {r: StampOrder() for r in robots}
        self._pending: TimeMsg | None = None
        """Stamp whose model is being gathered."""
        self._published: int | None = None
        """Stamp (ns) of the newest published model."""
        self._pub = self.create_publisher(
            TeamWorldModel, f"{team_namespace(team)}/team_world_model", qos.STATE)
        for robot, topic in zip(robots, topics, strict=True):
            # raw: read by omni_runtime.cdr (rclpy's LocalWorld costs some 3 times as much)
            self.create_subscription(LocalWorld, topic, partial(self._on_world, robot),
                                     qos.STATE, raw=True, local_messages=True)

    def on_parameters_changed(self, names: list[str]) -> None:
        try:
            self.core.configure(params_from(self.params))
        except ValueError as err:
            self.get_logger().error(f"parameters {names} refused, previous thresholds kept: "
                                    f"{err}")

    def diagnostic_values(self) -> dict[str, str]:
        values = {f"filtered: {k}": str(v) for k, v in sorted(self.core.stats.items())}
        model = self.core.model
        if model is not None:
            values["opponents"] = str(len(model.opponents))
            values["active robots"] = str(sum(r.active for r in model.robots))
        return values

    # -- input ----------------------------------------------------------------------------
    def _on_world(self, robot: str, data: bytes | LocalWorld) -> None:
        try:
            msg = cdr.local_world(data)
            report = report_from_msg(msg)
        except cdr.CdrError as err:
            self.reject(f"local world of {robot} that does not decode: {err}")
            return
        except ReportError as err:
            self.reject(str(err))
            return
        if report.robot == robot and self._orders[robot].check(report.stamp) == "jumped":
            # a restarted simulator or replay (or the first genuine stamp after a bogus
            # far-future one): a new world model from these reports on
            self.reject(f"local world stamps of {robot} jumped back in time: model restarted")
            self.core = WorldModelConstructor(self.team, list(self.core.robots),
                                              params_from(self.params))
            self._orders = {r: StampOrder() for r in self._orders}
            self._orders[robot].check(report.stamp)
            self._pending, self._published = None, None
        reason = self.core.check(report)
        if reason is None and report.robot != robot:
            reason = f"local world of robot {report.robot!r} on {robot}'s topic"
        if reason is not None:
            self.reject(reason)
            return
        stamp = _ns(msg.header.stamp)
        if self._pending is not None and stamp > _ns(self._pending):
            self._emit()  # a newer tick began: the pending one goes out with what came
        self.core.add(report, checked=True)  # fusing changed nothing check() looks at
        if self._pending is None and (self._published is None or stamp > self._published):
            self._pending = msg.header.stamp
        if self._pending is not None and self._complete(self._pending):
            self._emit()

    def _complete(self, stamp: TimeMsg) -> bool:
        t = stamp_to_sec(stamp)
        for r in self.core.awaited(t):
            last = self.core.last_stamp(r)
            if last is None or last < t:
                return False
        return True

    # -- output ---------------------------------------------------------------------------
    def _emit(self) -> None:
        stamp = self._pending
        assert stamp is not None
        self._pending = None
        self._published = _ns(stamp)
        model = self.core.fuse(stamp_to_sec(stamp))
        self._pub.publish(model_to_msg(model, stamp))
