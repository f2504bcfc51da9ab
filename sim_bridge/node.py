"""Sim bridge: the pybullet world standing in for eight robots' hardware, and the referee.

Per robot ``/<team>/<robot>`` it serves exactly the hardware flows a motor board serves (DESIGN.md
"Sim and real"): ``motor_voltages`` and ``kicker_command`` in; passive-wheel encoders
``joint_states`` (every tick), the omni-camera ``image`` (``sensor_msgs/Image`` rgb8, at
``camera_rate``) and ``kicker_state`` out. ``kicker_state`` goes out on the camera's ticks when
it differs from the last one sent (a kick, a head charging, the ball coming or going, a handler
switched) and at least every ``kicker_refresh`` s of sim time: a charged kicker with no ball
sends the same state 30 times a second otherwise, and in a 4v4 match those 240 messages a
second cost the sim 5.6 % of its time (py-spy, this session's match) and the robots' processes
and the match observer as much again to take. A real board's driver (``motor_board``) sends its
status frames at their own rate; the nodes take either. Globally: ``/clock``,
``/sim/ground_truth`` (evaluation tools and the recorder only), the referee's ``/referee/state``
(latched) and ``/referee/command`` (the command stream), and ``/sim/markers``
(``visualization_msgs/MarkerArray``: field, goals, flags, robots, ball) for Foxglove or RViz.

Time is the bridge's (:mod:`sim_bridge.bridge`): lockstep by default, the same seed giving the
same run. An image is due on the ticks :func:`omni_runtime.schedule.frame_due` gives for
``camera_rate``, the rule localization waits by. With ``publish_pose`` it also publishes a
``pose`` from the ground truth plus the chapter's AWGN (Fig. 6), standing in for localization when a
test runs the control stack without vision.

Encoders and images go out serialized (CDR built from the fields,
:func:`omni_runtime.cdr.serialized`; ``Publisher.publish`` takes the bytes): the parts that never
change (frame id, joint names, image size) are serialized once per robot, and a tick packs the stamp
and the angles, an image adds its pixels with one copy. Building the message and having rclpy
convert and serialize it cost more than Fast DDS's own send: per message, in the publishing thread,
with one reader in another process (this session, loaded machine), ``JointState`` 215 -> 135 us and
the 240 x 240 ``Image`` 350 -> 261 us (eight encoders every tick and eight images per camera tick).
In a process with intra-process delivery (:mod:`omni_runtime.intra`, whose subscriptions share the
message object) the bridge publishes the messages themselves, built field by field.

    omni-sim [--ros-args -p camera_rate:=0.0 -p seed:=3 ...]
"""

from __future__ import annotations

import functools
import math
import random
import struct
import sys
from collections.abc import Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point, PoseWithCovarianceStamped
from omni_msgs.msg import KickerCommand, KickerHead, Placement, RefereeCommand, RefereeState
from omni_msgs.msg import KickerState as KickerStateMsg
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from omni_kinematics.geometry import RobotParams
from omni_kinematics.node import ROBOT_PARAMS, robot_params_from
from omni_runtime import cdr, qos
from omni_runtime.convert import yaw_to_quaternion
from omni_runtime.field import FieldGeometry
from omni_runtime.intra import IntraPublisher
from omni_runtime.names import FIELD_FRAME
from omni_runtime.node import all_finite, sec_to_stamp
from omni_runtime.params import Param, ParameterError
from omni_runtime.process import NodeSpec, run_nodes
from omni_runtime.schedule import frame_due
from omni_vision.mirror import MirrorModel
from omni_vision.node import OPENCV_THREADS, use_opencv_threads
from sim_bridge.bridge import BRIDGE_PARAMS, BridgeNode
from sim_bridge.camera import OmniCameraRenderer, RobotDisc
from sim_bridge.lockstep import Voltages
from sim_bridge.model_node import noisy_pose
from sim_bridge.referee import Referee, RefereeConfig
from sim_bridge.world import RobotSpec, SimParams, World, default_robots

__all__ = ["SimBridgeNode", "main"]

_LINEUP = default_robots(FieldGeometry())
_DEFAULTS: dict[str, list[str] | list[float]] = {
    "robots": [f"/{s.key}" for s in _LINEUP],
    "poses": [float(v) for s in _LINEUP for v in s.pose]}
_TEAM_COLOUR = {"cyan": ColorRGBA(r=0.0, g=0.8, b=0.9, a=1.0),
                "magenta": ColorRGBA(r=0.9, g=0.0, b=0.7, a=1.0)}


_ODOMETERS = ("odo1", "odo2", "odo3")
_POSITIONS = struct.Struct("<3d")
_NO_VELOCITY_EFFORT = b"\0" * 8
"""JointState's velocity and effort: no elements (their counts, 8-aligned after the positions)."""


def _bridge_params() -> tuple[Param, ...]:
    """BRIDGE_PARAMS with the sim's defaults: eight robots at the kick-off line-up."""
    out = []
    for p in BRIDGE_PARAMS:
        if p.name in _DEFAULTS:
            p = Param(p.name, _DEFAULTS[p.name], p.description, p.min, p.max, p.choices)
        out.append(p)
    return tuple(out)


class SimBridgeNode(BridgeNode):
    """pybullet world + omni-cameras + referee behind the per-robot hardware flows."""

    PARAMS = (
        *ROBOT_PARAMS,
        *_bridge_params(),
        Param("physics_rate", 500.0, "physics steps per sim second, Hz", min=500.0, max=5000.0),
        Param("mu", 0.8, "drive wheel-carpet friction: the ground-contact limit, -",
              min=0.05, max=3.0),
        Param("encoder_counts", 2048, "passive-wheel encoder counts per revolution",
              min=1, max=1_000_000),
        Param("slip_noise", 0.001, "passive-wheel slip noise, m/sqrt(s) per m/s^2", min=0.0,
              max=1.0),
        Param("ball", [0.0, 0.0], "ball start position x, y, field frame, m"),
        Param("camera_rate", 30.0, "omni-camera frames per sim second (0: no cameras), Hz",
              min=0.0, max=200.0),
        Param("camera_size", 240, "omni-camera image width and height, px", min=32, max=2048),
        Param("camera_noise", 2.0, "pixel noise std. dev., grey levels", min=0.0, max=64.0),
        Param("kicker_refresh", 1.0, "kicker_state goes out on a camera tick when it changed, "
              "and at least this often (0: on every camera tick), s of sim time", min=0.0,
              max=60.0),
        OPENCV_THREADS,
        Param("referee", True, "run the automatic referee"),
        Param("referee_place_robots", False, "teleport every robot to its spot at kick-offs "
              "(off: the robots walk there, as in the MSL rules)"),
        Param("referee_start", "kickoff", "open the match with a kick-off, or straight in play "
              "(scenario tests place robots and ball on /sim/place)",
              choices=("kickoff", "play")),
        Param("half_length", 600.0, "playing time of a half, s", min=1.0, max=3600.0),
        Param("half_time_break", 60.0, "half-time break, s", min=0.0, max=3600.0),
        Param("publish_pose", False, "publish pose = ground truth + AWGN (stands in for "
              "localization)"),
        Param("pose_noise_xy", 0.01, "std. dev. of that pose's noise, m (eq. 42)",
              min=0.0, max=1.0),
        Param("pose_noise_theta", 0.01, "std. dev. of that heading's noise, rad", min=0.0,
              max=1.0),
        Param("markers_rate", 10.0, "MarkerArray per sim second (0: none), Hz", min=0.0,
              max=100.0),
    )

    def __init__(self, name: str = "sim", **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        self.field = FieldGeometry()
        robot: RobotParams = robot_params_from(p)
        if len(p["ball"]) != 2:
            raise ParameterError(f"{self.get_fully_qualified_name()}: parameter 'ball' has "
                                 f"{len(p['ball'])} values; allowed: x, y")
        specs = [RobotSpec(team, name_, pose, robot)
                 for (team, name_), pose in zip(self.robot_ids, self.start_poses, strict=True)]
        try:
            self.world = World(self.field, specs, params=SimParams(
                physics_rate=p["physics_rate"], mu=p["mu"], encoder_counts=p["encoder_counts"],
                slip_noise=p["slip_noise"]), seed=p["seed"], ball=tuple(p["ball"]))
        except ValueError as err:
            raise ParameterError(f"{self.get_fully_qualified_name()}: {err}") from None
        self._keys = {ns: ns.strip("/") for ns in self.namespaces}
        self._rng = random.Random(p["seed"])
        self._camera = None
        if p["camera_rate"] > 0.0:
            use_opencv_threads(p["opencv_threads"])
            size = p["camera_size"]
            self._camera = OmniCameraRenderer(self.field, MirrorModel(width=size, height=size),
                                              noise_std=p["camera_noise"], seed=p["seed"])
        self.referee: Referee | None = None
        self._referee_state: RefereeState | None = None
        if p["referee"]:
            self.referee = Referee(self.field, RefereeConfig(
                half_length=p["half_length"], half_time_break=p["half_time_break"],
                place_robots=p["referee_place_robots"]))
            self.referee.start(kickoff=p["referee_start"] == "kickoff")
        self._joints = {ns: self.create_publisher(JointState, f"{ns}/joint_states", qos.SENSOR)
                        for ns in self.namespaces}
        self._images = {ns: self.create_publisher(Image, f"{ns}/image", qos.IMAGE)
                        for ns in self.namespaces}
        self._kicker = {ns: self.create_publisher(KickerStateMsg, f"{ns}/kicker_state",
                                                  qos.STATE) for ns in self.namespaces}
        self._poses = ({ns: self.create_publisher(PoseWithCovarianceStamped, f"{ns}/pose",
                                                  qos.SENSOR) for ns in self.namespaces}
                       if p["publish_pose"] else {})
        for ns in self.namespaces:
            self.create_subscription(KickerCommand, f"{ns}/kicker_command",
                                     functools.partial(self._on_kicker, ns), qos.COMMAND)
        self._ref_state_pub = self.create_publisher(RefereeState, "/referee/state", qos.LATCHED)
        self._ref_cmd_pub = self.create_publisher(RefereeCommand, "/referee/command", qos.STREAM)
        self._markers = self.create_publisher(MarkerArray, "/sim/markers", qos.LATCHED)
        self._placements: list[Placement] = []
        self.create_subscription(Placement, "/sim/place", self._placements.append, qos.COMMAND)
        self._marker_ids = {ns: i for i, ns in enumerate(self.namespaces)}
        # serialized encoder and camera messages (module docstring), unless a publisher also
        # hands its messages to subscriptions in this process (intra-process delivery)
        self._serialized = not any(isinstance(pub, IntraPublisher) and pub.intra is not None
                                   for pub in (*self._joints.values(), *self._images.values()))
        size = p["camera_size"]
        self._heads = {ns: (cdr.joint_state_head(f"{key}/base_link", _ODOMETERS),
                            cdr.image_head(f"{key}/base_link", size, size))
                       for ns, key in self._keys.items()}
        #: per robot, the kicker state last sent and its sim time
        self._kicker_sent: dict[str, tuple[Any, float]] = {}
        self.sensor_publishers = list(self._joints.values())
        self.start()

    # -- BridgeNode -------------------------------------------------------------------------
    def u_max(self) -> float:
        return float(self.params["robot.u_max"])

    def robot_truth(self, ns: str) -> tuple[float, float, float, float, float, float]:
        return self.world.robot_state(self._keys[ns])

    def ball_truth(self) -> tuple[float, float, float, float, float, float]:
        return self.world.ball_state()

    def advance(self, voltages: dict[str, Voltages], dt: float) -> None:
        self._apply_placements()
        for ns, u in voltages.items():
            self.world.set_voltages(self._keys[ns], u)
        self.world.step(dt)
        if self.referee is not None:
            self._referee_tick()

    def publish_sensors(self, stamp: TimeMsg) -> None:
        t, dt = self.lockstep.time, self.lockstep.dt
        prev = t - dt if self.lockstep.tick else None

        def due(rate: float) -> bool:
            return rate > 0.0 and frame_due(t, prev, 1.0 / rate)

        camera_tick = self._camera is not None and due(self.params["camera_rate"])
        robots = {ns: self.world.robot_state(key) for ns, key in self._keys.items()}
        ball = self.world.ball_state()
        discs = {ns: RobotDisc(s[0], s[1], team="cyan" if ns.startswith("/cyan/") else "magenta")
                 for ns, s in robots.items()} if camera_tick else {}
        for ns, key in self._keys.items():
            # a robot's image is rendered before any of its messages goes out: then they go
            # out together, and its process takes them in one executor round (a message that
            # wakes a process costs it some 150-250 us of CPU: bench/bench_publish.py)
            image = self._image(ns, key, stamp, robots[ns], discs, ball) if camera_tick else None
            self._joints[ns].publish(self._joint_state(ns, key, stamp))
            if ns in self._poses:
                x, y, th = robots[ns][:3]
                self._poses[ns].publish(noisy_pose(stamp, (x, y, th),
                                                   self.params["pose_noise_xy"],
                                                   self.params["pose_noise_theta"], self._rng))
            if image is not None:
                self._images[ns].publish(image)
                self._publish_kicker(ns, key, stamp)
        if due(self.params["markers_rate"]):
            self._publish_markers(stamp, robots, ball)

    def _apply_placements(self) -> None:
        pending, self._placements[:] = list(self._placements), []
        robots = set(self._keys.values())
        for p in pending:
            if not all_finite([p.x, p.y, p.theta, p.vx, p.vy]) or not self.field.inside(
                    p.x, p.y, self.field.margin):
                self.reject(f"placement of {p.object!r} at ({p.x}, {p.y}) is not on the carpet")
            elif p.object == "ball":
                self.world.place_ball(p.x, p.y, vx=p.vx, vy=p.vy)
            elif p.object in robots:
                self.world.place_robot(p.object, p.x, p.y, p.theta)
            else:
                self.reject(f"placement of unknown object {p.object!r}; allowed: ball, "
                            f"{', '.join(sorted(robots))}")

    # -- sensors ----------------------------------------------------------------------------
    def _joint_state(self, ns: str, key: str, stamp: TimeMsg) -> JointState | bytes:
        """Robot ``ns``'s passive-wheel encoder angles of this tick, serialized where the
        publisher sends to DDS only (module docstring), else as the message."""
        angles = self.world.encoder_angles(key)
        if self._serialized:
            return cdr.serialized(self._heads[ns][0], stamp, _POSITIONS.pack(*angles),
                                  _NO_VELOCITY_EFFORT)
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = f"{key}/base_link"
        js.name = list(_ODOMETERS)
        js.position = list(angles)
        return js

    def _image(self, ns: str, key: str, stamp: TimeMsg, pose: Sequence[float],
               discs: Mapping[str, RobotDisc], ball: Sequence[float]) -> Image | bytes:
        """Robot ``ns``'s omni-camera image of this tick (the others and the ball in view),
        serialized where the publisher sends to DDS only (module docstring), else as the
        message."""
        assert self._camera is not None
        others = [d for o, d in discs.items() if o != ns]
        frame = self._camera.render(pose[:3], others, (ball[0], ball[1], ball[2]))
        if self._serialized:  # the pixels are copied once, into the serialized message
            return cdr.serialized(self._heads[ns][1], stamp, frame.data)
        msg = Image()
        msg.header.stamp = stamp
        msg.header.frame_id = f"{key}/base_link"
        msg.height, msg.width = frame.shape[:2]
        msg.encoding = "rgb8"
        msg.step = frame.shape[1] * 3
        msg.data = frame.tobytes()
        return msg

    def _publish_kicker(self, ns: str, key: str, stamp: TimeMsg) -> None:
        """``ns``'s kicker state, if it changed since the last one sent or that one is
        ``kicker_refresh`` s old (module docstring)."""
        state = self.world.kicker_state(key)
        t = self.lockstep.time
        sent = self._kicker_sent.get(ns)
        if sent is not None and sent[0] == state \
                and t - sent[1] < self.params["kicker_refresh"] - 1e-9:
            return
        self._kicker_sent[ns] = (state, t)
        msg = KickerStateMsg(kicks=state.kicks, last_request_id=state.last_request_id,
                             ball_head=KickerStateMsg.NO_HEAD if state.ball_head is None
                             else state.ball_head)
        msg.header.stamp = stamp
        msg.header.frame_id = f"{key}/base_link"
        msg.heads = [KickerHead(angle=h.angle, charged=h.charged, charge=h.charge,
                                ball_present=h.ball_present, handler_on=h.handler_on)
                     for h in state.heads]
        self._kicker[ns].publish(msg)

    def _on_kicker(self, ns: str, msg: KickerCommand) -> None:
        key = self._keys[ns]
        if msg.head > 2 or not all_finite([msg.power]) or not 0.0 <= msg.power <= 1.0:
            self.reject(f"{ns}: kicker command with head {msg.head} / power {msg.power}; "
                        "allowed: head 0-2, power in [0, 1]")
            return
        if msg.action == KickerCommand.KICK:
            self.world.kick(key, msg.head, msg.power)
        elif msg.action in (KickerCommand.HANDLER_ON, KickerCommand.HANDLER_OFF):
            self.world.set_handler(key, msg.head, msg.action == KickerCommand.HANDLER_ON)
        elif msg.action != KickerCommand.NONE:
            self.reject(f"{ns}: unknown kicker action {msg.action}")

    # -- referee ----------------------------------------------------------------------------
    def _referee_tick(self) -> None:
        assert self.referee is not None
        t = self.world.time
        bx, by, bz = self.world.ball_state()[:3]
        robots = {key: self.world.robot_state(key)[:2] for key in self._keys.values()}
        out = self.referee.update(t, (bx, by, bz), robots, self.world.last_touch())
        if out.ball_placement is not None:
            self.world.place_ball(*out.ball_placement)
        for key, (x, y, th) in out.robot_placements.items():
            if key in robots:
                self.world.place_robot(key, x, y, th)
        for cmd in out.commands:
            msg = RefereeCommand(command=int(cmd.command), team=int(cmd.team),
                                 counter=cmd.counter)
            msg.header.stamp = sec_to_stamp(cmd.stamp)
            msg.header.frame_id = FIELD_FRAME
            if cmd.ball_placement is not None:
                msg.ball_placement = Point(x=cmd.ball_placement[0], y=cmd.ball_placement[1])
            self._ref_cmd_pub.publish(msg)
        state = self.referee.state
        if out.commands or self._referee_state is None or self.lockstep.tick % 100 == 0:
            self._publish_referee_state(state)

    def _publish_referee_state(self, state: Any) -> None:
        msg = RefereeState(stage=int(state.stage), score_cyan=state.score_cyan,
                           score_magenta=state.score_magenta,
                           half_time_elapsed=state.half_time_elapsed,
                           half_time_left=state.half_time_left,
                           cyan_defends_negative_x=state.cyan_defends_negative_x)
        msg.command.command = int(state.command)
        msg.command.team = int(state.team)
        msg.command.counter = state.counter
        if state.ball_placement is not None:
            msg.command.ball_placement = Point(x=state.ball_placement[0],
                                               y=state.ball_placement[1])
        msg.header.frame_id = FIELD_FRAME
        msg.header.stamp = sec_to_stamp(self.world.time)
        msg.command.header = msg.header
        self._referee_state = msg
        self._ref_state_pub.publish(msg)

    # -- view -------------------------------------------------------------------------------
    def _publish_markers(self, stamp: TimeMsg, robots: Mapping[str, tuple[float, ...]],
                         ball: Sequence[float]) -> None:
        f = self.field
        markers = []

        def marker(mid: int, kind: int, x: float, y: float, z: float, sx: float, sy: float,
                   sz: float, colour: ColorRGBA, ns: str, yaw: float = 0.0) -> Marker:
            m = Marker(id=mid, type=kind, action=Marker.ADD, ns=ns, color=colour)
            m.header.stamp = stamp
            m.header.frame_id = FIELD_FRAME
            m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
            m.pose.orientation = yaw_to_quaternion(yaw)
            m.scale.x, m.scale.y, m.scale.z = sx, sy, sz
            return m

        green = ColorRGBA(r=0.1, g=0.5, b=0.1, a=1.0)
        markers.append(marker(0, Marker.CUBE, 0.0, 0.0, -0.01, f.length + 2 * f.margin,
                              f.width + 2 * f.margin, 0.02, green, "field"))
        for i, (goal, colour) in enumerate((("yellow", ColorRGBA(r=1.0, g=0.85, b=0.0, a=1.0)),
                                            ("blue", ColorRGBA(r=0.0, g=0.2, b=1.0, a=1.0)))):
            gx, _ = f.goal_centre(goal)
            gx += math.copysign(f.goal_depth / 2.0, gx)
            markers.append(marker(1 + i, Marker.CUBE, gx, 0.0, f.goal_height / 2.0,
                                  f.goal_depth, f.goal_width, f.goal_height, colour, "goals"))
        for i, flag in enumerate(f.flags()):
            markers.append(marker(10 + i, Marker.CYLINDER, flag.x, flag.y, f.flag_height / 2.0,
                                  2 * f.flag_radius, 2 * f.flag_radius, f.flag_height,
                                  ColorRGBA(r=0.9, g=0.9, b=0.2, a=1.0), "flags"))
        for ns, (x, y, th, *_rest) in robots.items():
            team = ns.split("/")[1]
            markers.append(marker(100 + self._marker_ids[ns], Marker.CYLINDER, x, y, 0.3, 0.5,
                                  0.5, 0.6, _TEAM_COLOUR[team], "robots", th))
        markers.append(marker(200, Marker.SPHERE, ball[0], ball[1], ball[2],
                              2 * f.ball_radius, 2 * f.ball_radius, 2 * f.ball_radius,
                              ColorRGBA(r=1.0, g=0.5, b=0.0, a=1.0), "ball"))
        self._markers.publish(MarkerArray(markers=markers))

    def destroy_node(self) -> None:
        self.world.close()
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """``omni-sim``: the sim bridge alone (robots driven by other processes or scripts)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args[:1] == ["--ros-args"]:
        args = args[1:]
    elif args:
        print("usage: omni-sim [--ros-args -p name:=value ... --params-file FILE]",
              file=sys.stderr)
        return 2
    return run_nodes([NodeSpec("sim_bridge.node:SimBridgeNode", "sim")], args)


if __name__ == "__main__":
    sys.exit(main())
