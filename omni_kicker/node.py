"""Kicker node of one robot (chapter 6): kick requests in, head commands and the aim out.

Runs under the robot's namespace ``/<team>/<robot>``.

Subscribes
    ``kick_request`` (``omni_msgs/KickRequest``, COMMAND): direction (field frame), power, mode.
    ``kicker_state`` (``omni_msgs/KickerState``, STATE): from sim_bridge or motor_board.
    ``pose`` (``geometry_msgs/PoseWithCovarianceStamped``, SENSOR): frame ``field``.
    ``local_world`` (``omni_msgs/LocalWorld``, STATE): the robot's own view of the ball, used
    only for the ball handler.
Publishes
    ``kicker_command`` (``omni_msgs/KickerCommand``, COMMAND): KICK on the chosen head, and
    HANDLER_ON / HANDLER_OFF. Stamped with the newest input stamp, frame
    ``<team>/<robot>/base_link``.
    ``kick_aim`` (``geometry_msgs/PoseStamped``, STATE, frame ``field``): while a request is
    open, the heading the robot must turn to so the chosen head points along the request's
    direction (the orientation's yaw; the position is the robot's own), so the Role Engine can
    turn the robot (MotionGoal HEADING_FIXED with that yaw). Sent when it changes and at least
    every ``aim_period``; ``header.stamp`` the newest input stamp.
    ``kicker_status`` (``omni_msgs/KickerState``, STATE): every kicker state relayed, with
    ``last_request_id`` the newest request that ended DONE (its kick was counted by the kicker);
    also sent at once when a request ends.
    ``kick_failed`` (``std_msgs/UInt32``, COMMAND): the id of a request that ended FAILED
    (timeout, kick not confirmed, superseded by a newer request) or was refused as malformed.

Requests (:class:`omni_kicker.heads.KickSequence`): one at a time; a new id supersedes the open
one (which fails), a repeat of the open id is ignored, and a request of mode CANCEL ends the open
one (it fails, "cancelled") without starting another. Steps run when an input arrives (kicker
state, pose, request: DESIGN "Time"), on the clock of the input stamps, so a lockstep run is
exact. A request for direction ``d``: while no usable head has the ball the aim is for the head
that would turn least (the head to catch with); once a head has it, that head, even if another
would turn less. It fires when that head is within ``aim_tolerance`` (PASS:
``pass_aim_tolerance``) of its heading and charged; the power is the request's, for both modes
(for a pass the Role Engine picks it with :func:`omni_kicker.heads.pass_power`).

Parameters: ``heads`` (read-only; 1 or 3, 2 is refused at start): with 1 only head 0 kicks and
catches, as on a one-head robot. Tolerances, timeouts and handler distances may change at run
time; a change that leaves ``handler.far`` below ``handler.near`` is refused.

Ball handler (decided here, automatically; no request needed): the handler of the head holding
or sensing the ball is on, and so is that of the head facing a ball (from ``local_world`` and the
pose) nearer than ``handler.near`` m, until it is farther than ``handler.far`` m; every other
handler is off (:func:`omni_kicker.heads.handler_head`). A command goes out when the wanted state
differs from what the kicker reports and was not sent in the last ``handler.resend`` s. It is
decided on every kicker state and every local world (the sim sends kicker states only when they
change, so the ball's approach shows in the local world first).
``handler.mode: off`` leaves the handlers alone.

Refused and counted on ``/diagnostics`` (:meth:`OmniNode.reject`), never acted on: a request with
a non-finite direction, power outside [0, 1], an unknown mode, id 0 or a frame other than
``field`` (empty is read as ``field``); a kicker state with an unknown ``ball_head`` or a
non-finite charge; a pose that is not finite or not in ``field``; a local world ball that is not
finite.
"""

from __future__ import annotations

import math
from typing import Any

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from omni_msgs.msg import KickerCommand, KickerState, KickRequest, LocalWorld
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from std_msgs.msg import UInt32

from omni_kicker.heads import (
    FireCommand,
    HeadReading,
    KickerConfig,
    KickerReading,
    KickSequence,
    Mode,
    Phase,
    Request,
    handler_head,
)
from omni_runtime import qos
from omni_runtime.convert import quaternion_to_yaw, yaw_to_quaternion
from omni_runtime.names import FIELD_FRAME, base_frame, parse_robot_namespace
from omni_runtime.node import OmniNode, StampOrder, all_finite, sec_to_stamp, stamp_to_sec
from omni_runtime.params import Param, ParameterError

__all__ = ["KickerNode"]

assert (Mode.KICK, Mode.PASS) == (KickRequest.KICK, KickRequest.PASS)


class KickerNode(OmniNode):
    """Kick requests -> head commands, aim and status (see module docstring)."""

    PARAMS = (
        Param("heads", 3, "kicker heads used: 1 (head 0 only) or 3 (0, 120, 240 deg)",
              min=1, max=3, read_only=True),
        Param("aim_tolerance", 0.05, "KICK fires within this heading error, rad",
              min=0.001, max=1.0),
        Param("pass_aim_tolerance", 0.03, "PASS fires within this heading error, rad",
              min=0.001, max=1.0),
        Param("timeout", 5.0, "a request not done this long after it came fails, s",
              min=0.1, max=60.0),
        Param("confirm_timeout", 0.5, "a fired kick must show in KickerState.kicks within, s",
              min=0.01, max=5.0),
        Param("aim_period", 0.1, "kick_aim at least this often while a request is open, s",
              min=0.01, max=10.0),
        Param("handler.mode", "auto", "ball handler: auto (see the node's docs) or off",
              choices=("auto", "off")),
        Param("handler.near", 0.6, "ball nearer than this (robot centre): facing head's "
              "handler on, m", min=0.05, max=5.0),
        Param("handler.far", 0.8, "handler stays on until the ball is farther than this, m",
              min=0.05, max=5.0),
        Param("handler.resend", 0.2, "a handler command not reflected in the state is resent "
              "after, s", min=0.01, max=10.0),
        Param("ball_timeout", 0.5, "a local_world ball older than this is not used, s",
              min=0.01, max=10.0),
    )

    def __init__(self, name: str = "kicker", **kw: Any) -> None:
        super().__init__(name, **kw)
        try:
            team, robot = parse_robot_namespace(self.get_namespace())
            self._base_frame = base_frame(team, robot)
        except ValueError:
            self._base_frame = "base_link"
        self._config = self._make_config()
        self.add_on_set_parameters_callback(self._check_together)
        self._now: float | None = None  # newest input stamp, s
        self._order = StampOrder()
        self._pose: tuple[float, float, float] | None = None
        self._reading: KickerReading | None = None
        self._state_msg: KickerState | None = None
        self._ball: tuple[float, float, float] | None = None  # x, y (field), stamp
        self._seq: KickSequence | None = None
        self._pending: Request | None = None  # came before any input stamp
        self.last_done = 0
        self.done = 0
        self.failed = 0
        self._aim_sent: tuple[float, float] | None = None  # (heading, time)
        self._handler_sent: list[tuple[bool, float] | None] = [None, None, None]
        self._handler_head: int | None = None
        self._cmd_pub = self.create_publisher(KickerCommand, "kicker_command", qos.COMMAND)
        self._aim_pub = self.create_publisher(PoseStamped, "kick_aim", qos.STATE)
        self._status_pub = self.create_publisher(KickerState, "kicker_status", qos.STATE)
        self._failed_pub = self.create_publisher(UInt32, "kick_failed", qos.COMMAND)
        self.create_subscription(KickRequest, "kick_request", self._on_request, qos.COMMAND)
        self.create_subscription(KickerState, "kicker_state", self._on_state, qos.STATE)
        self.create_subscription(PoseWithCovarianceStamped, "pose", self._on_pose, qos.SENSOR)
        self.create_subscription(LocalWorld, "local_world", self._on_world, qos.STATE)

    @property
    def pose(self) -> tuple[float, float, float] | None:
        """The newest accepted pose ``(x, y, theta)``, field frame."""
        return self._pose

    @property
    def sequence(self) -> KickSequence | None:
        """The request being served or the last one served (None before any)."""
        return self._seq

    # -- configuration --------------------------------------------------------------------
    def _make_config(self) -> KickerConfig:
        p = self.params
        try:
            return KickerConfig(
                heads=p["heads"], aim_tolerance=p["aim_tolerance"],
                pass_aim_tolerance=p["pass_aim_tolerance"], timeout=p["timeout"],
                confirm_timeout=p["confirm_timeout"], handler_near=p["handler.near"],
                handler_far=p["handler.far"])
        except ValueError as err:
            raise ParameterError(f"{self.get_fully_qualified_name()}: {err}") from None

    def _check_together(self, params: list[Parameter]) -> SetParametersResult:
        """Refuse a run-time change that breaks the config as a whole (handler.far < near)."""
        values = dict(self.params)
        values.update({p.name: p.value for p in params if p.name in values})
        try:
            KickerConfig(heads=values["heads"], handler_near=float(values["handler.near"]),
                         handler_far=float(values["handler.far"]))
        except (ValueError, TypeError) as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def on_parameters_changed(self, names: list[str]) -> None:
        self._config = self._make_config()
        if self._seq is not None:
            self._seq.config = self._config

    def diagnostic_values(self) -> dict[str, str]:
        seq = self._seq
        return {"phase": seq.phase.value if seq else "idle",
                "request": str(seq.request.request_id) if seq else "0",
                "done": str(self.done), "failed": str(self.failed),
                "last done": str(self.last_done)}

    # -- inputs ---------------------------------------------------------------------------
    def _advance_clock(self, t: float) -> None:
        """The kicker's time is its newest input stamp; a jump back (a restarted simulator,
        or a genuine stamp after a bogus far-future one) restarts it."""
        kind = self._order.check(t)
        if kind == "jumped":
            self.reject("input stamps jumped back in time: kicker clock restarted")
        if kind != "stale":
            self._now = t

    def _on_request(self, msg: KickRequest) -> None:
        if msg.mode == KickRequest.CANCEL:
            self._cancel(msg.request_id)
            return
        try:
            if msg.header.frame_id not in ("", FIELD_FRAME):
                raise ValueError(f"direction in frame {msg.header.frame_id!r}; the field-frame "
                                 f"angle is needed ({FIELD_FRAME!r} or empty)")
            if msg.mode not in (KickRequest.KICK, KickRequest.PASS):
                raise ValueError(f"mode {msg.mode} is not KICK (0) or PASS (1)")
            req = Request(request_id=msg.request_id, direction=msg.direction, power=msg.power,
                          mode=Mode(msg.mode))
        except ValueError as err:
            self.reject(f"kick request {msg.request_id} refused: {err}")
            if msg.request_id:
                self._failed_pub.publish(UInt32(data=msg.request_id))
            return
        seq = self._seq
        if seq is not None and not seq.finished and seq.request.request_id == req.request_id:
            return  # a repeat of the open request
        if seq is not None and not seq.finished:
            seq.fail(f"superseded by request {req.request_id}")
            self._finish(seq)
        if self._now is None:  # no input yet: its clock starts with the first one
            old = self._pending
            if old is not None and old.request_id != req.request_id:
                self._report_failed(old.request_id)
            self._pending, self._seq = req, None
            return
        self._seq = KickSequence(req, self._config, self._now)
        self._step()

    def _cancel(self, request_id: int) -> None:
        """End the open request (or the one waiting for the first input): its sender no longer
        wants the kick. Without this a request lived out its ``timeout`` after the behaviour
        that sent it had ended, and fired when a ball next came to the head with the aim right
        (seen: a pass requested at 74.5 s fired at 76.5 s, during the dribble that followed)."""
        seq, pending = self._seq, self._pending
        if seq is not None and not seq.finished:
            seq.fail(f"cancelled by request {request_id}")
            self._finish(seq)
            self._publish_status()
        elif pending is not None:
            self._pending = None
            self._report_failed(pending.request_id)

    def _on_state(self, msg: KickerState) -> None:
        try:
            if msg.ball_head != KickerState.NO_HEAD and msg.ball_head > 2:
                raise ValueError(f"ball_head {msg.ball_head} is not 0, 1, 2 or NO_HEAD (255)")
            if not all_finite([v for h in msg.heads for v in (h.charge, h.angle)]):
                raise ValueError("non-finite charge or head angle")
            reading = KickerReading(
                heads=tuple(HeadReading(charged=bool(h.charged),  # type: ignore[arg-type]
                                        ball_present=bool(h.ball_present),
                                        handler_on=bool(h.handler_on)) for h in msg.heads),
                ball_head=None if msg.ball_head == KickerState.NO_HEAD else int(msg.ball_head),
                kicks=int(msg.kicks))
        except ValueError as err:
            self.reject(f"kicker state refused: {err}")
            return
        self._advance_clock(stamp_to_sec(msg.header.stamp))
        self._reading, self._state_msg = reading, msg
        self._step()
        self._handler()
        self._publish_status()

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id != FIELD_FRAME:
            self.reject(f"pose in frame {msg.header.frame_id!r}, not {FIELD_FRAME!r}")
            return
        p = msg.pose.pose
        pose = (p.position.x, p.position.y, quaternion_to_yaw(p.orientation))
        if not all_finite(pose):
            self.reject("non-finite pose")
            return
        self._advance_clock(stamp_to_sec(msg.header.stamp))
        self._pose = pose
        self._step()

    def _on_world(self, msg: LocalWorld) -> None:
        if not msg.ball_visible:
            return
        b = msg.ball.position
        if not all_finite([b.x, b.y]):
            self.reject("non-finite ball in local_world")
            return
        self._ball = (b.x, b.y, stamp_to_sec(msg.header.stamp))
        self._handler()  # the ball moved: kicker states come only when they change

    # -- the request ----------------------------------------------------------------------
    def _step(self) -> None:
        if self._now is None:
            return
        if self._pending is not None:
            self._seq, self._pending = KickSequence(self._pending, self._config, self._now), None
        seq = self._seq
        if seq is None or seq.finished:
            return
        fire = seq.step(self._now, None if self._pose is None else self._pose[2], self._reading)
        if fire is not None:
            self._fire(fire)
        if seq.finished:
            self._finish(seq)
            self._publish_status()
        else:
            self._publish_aim(seq)

    def _command(self, head: int, action: int, power: float = 0.0, request_id: int = 0) -> None:
        cmd = KickerCommand(head=head, action=action, power=power, request_id=request_id)
        cmd.header.stamp = sec_to_stamp(self._now or 0.0)
        cmd.header.frame_id = self._base_frame
        self._cmd_pub.publish(cmd)

    def _fire(self, fire: FireCommand) -> None:
        self._command(fire.head, KickerCommand.KICK, fire.power, fire.request_id)

    def _finish(self, seq: KickSequence) -> None:
        rid = seq.request.request_id
        if seq.phase is Phase.DONE:
            self.last_done, self.done = rid, self.done + 1
        else:
            self.get_logger().warning(f"kick request {rid} failed: {seq.reason}")
            self._report_failed(rid)
        self._aim_sent = None

    def _report_failed(self, request_id: int) -> None:
        """Count a request that ended without its kick and say so on ``kick_failed``."""
        self.failed += 1
        self._failed_pub.publish(UInt32(data=request_id))

    def _publish_aim(self, seq: KickSequence) -> None:
        if seq.heading is None or self._now is None:
            return
        last = self._aim_sent
        if last is not None and abs(last[0] - seq.heading) < 1e-6 \
                and self._now - last[1] < self.params["aim_period"]:
            return
        self._aim_sent = (seq.heading, self._now)
        msg = PoseStamped()
        msg.header.stamp = sec_to_stamp(self._now)
        msg.header.frame_id = FIELD_FRAME
        if self._pose is not None:
            msg.pose.position.x, msg.pose.position.y = self._pose[0], self._pose[1]
        msg.pose.orientation = yaw_to_quaternion(seq.heading)
        self._aim_pub.publish(msg)

    def _publish_status(self) -> None:
        src = self._state_msg
        msg = KickerState() if src is None else KickerState(
            heads=list(src.heads), ball_head=src.ball_head, kicks=src.kicks)
        if src is not None:
            msg.header = src.header
        msg.last_request_id = self.last_done
        self._status_pub.publish(msg)

    # -- ball handler ---------------------------------------------------------------------
    def _ball_body(self) -> tuple[float, float] | None:
        if self._ball is None or self._pose is None or self._now is None:
            return None
        bx, by, t = self._ball
        if self._now - t > self.params["ball_timeout"]:
            return None
        x, y, th = self._pose
        c, s = math.cos(th), math.sin(th)
        dx, dy = bx - x, by - y
        return (c * dx + s * dy, -s * dx + c * dy)

    def _handler(self) -> None:
        if self.params["handler.mode"] == "off" or self._reading is None or self._now is None:
            return
        want = handler_head(self._ball_body(), self._reading, self._handler_head, self._config)
        self._handler_head = want
        for i, h in enumerate(self._reading.heads):
            on = i == want
            if h.handler_on == on:
                self._handler_sent[i] = None
                continue
            sent = self._handler_sent[i]
            if sent is not None and sent[0] == on \
                    and self._now - sent[1] < self.params["handler.resend"]:
                continue
            self._handler_sent[i] = (on, self._now)
            self._command(i, KickerCommand.HANDLER_ON if on else KickerCommand.HANDLER_OFF)
