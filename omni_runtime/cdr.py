"""CDR by hand for the busiest messages: the simulator's sensor messages built as bytes, and
JointState, MotorVoltages, LocalWorld and TeamWorldModel read from their bytes (the last three
also written, and a robot's Odometry, PoseWithCovarianceStamped, VisionObservations,
MotionStatus and KickerState, DiagnosticArray, JointState and GroundTruth: :func:`writer`).

Each tick every robot's odometry takes a ``sensor_msgs/JointState`` from the simulator (or the
motor board), and the simulator takes a ``omni_msgs/MotorVoltages`` from every robot's control:
1,600 messages per sim second in a 4v4 match, each in another process. rclpy's take turns each
into a Python message (rcl's deserialization, then ``convert_to_py`` field by field). Measured
on this machine, one JointState a 2 ms apart (cold caches, as in a match): 125 us of the reader's
main thread for the message against 50-60 us for the bytes. These readers subscribe raw and read
the few fields they use here.

The world model takes every robot's ``omni_msgs/LocalWorld`` (4 x 30 a second per team) and each
robot's role engine the team's ``omni_msgs/TeamWorldModel`` (30 a second): nested messages whose
Python objects cost rclpy far more than their bytes. In a 4v4 match (this machine, a slow hour,
main thread per take): 240 us a LocalWorld and 300 us a TeamWorldModel; warm, 91 and 71 us for
the message against 29 and 30 us read here. :func:`local_world` and
:func:`team_world_model` give the message's fields as attributes under the message's own names
(``SimpleNamespace`` views: sequences of messages as lists, fixed arrays as tuples), so the code
that reads the message reads the view unchanged; the header's stamp is a
``builtin_interfaces/Time``, which an outgoing message can take.

Every reader also takes the message itself (what :mod:`omni_runtime.intra` hands a subscription
made with ``local_messages=True`` by a publisher in the same process) and reads it the same way.

Writing (the simulator): the fixed fields of a robot's JointState and Image after their stamp
are built once (:func:`joint_state_head`, :func:`image_head`); each tick's message is the
encapsulation, the stamp, that head and the values (:func:`serialized`), the pixels copied once.
MotorVoltages, LocalWorld and TeamWorldModel are written whole here (:func:`writer`,
:func:`serialize`), wherever :mod:`omni_runtime.intra` sends them to DDS or keeps them for a tap.

The layout is plain CDR as rmw_fastrtps writes it (XCDR1, little endian: encapsulation
``00 01 00 00``), each primitive aligned to its size counted from the end of the 4-byte
encapsulation header, strings as a u32 length (NUL included) then the bytes and NUL, sequences as
a u32 count then the elements. Bytes in any other encapsulation are handed to rclpy's
``deserialize_message``; bytes that do not hold the message raise :class:`CdrError` (the caller
rejects them, as it rejects a malformed message).
"""

from __future__ import annotations

import functools
import importlib
import struct
from collections.abc import Callable, Sequence
from types import SimpleNamespace as View
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from rclpy.serialization import deserialize_message, serialize_message

__all__ = ["CdrError", "image_head", "joint_state", "joint_state_head", "local_world",
           "motor_voltages", "serialize", "serialized", "team_world_model", "writer"]

_PLAIN_LE = b"\x00\x01\x00\x00"
"""Encapsulation header of a serialized message: plain CDR, little endian (as rmw_fastrtps)."""
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_PAD = (b"", b"\0", b"\0\0", b"\0\0\0")  # the padding to a 4-byte boundary, by its length
_STAMP = struct.Struct("<iI")


def _layouts(fields: str) -> list[struct.Struct]:
    """A struct's primitive ``fields`` (``struct`` codes, space-separated, a count before a code
    for several: ``"B I 10d"``) as one ``struct.Struct`` for each offset modulo 8 it can start
    at: the padding before each field (to its size, counted from the payload's start) depends
    on it."""
    out = []
    for start in range(8):
        at, fmt = start, "<"
        for field in fields.split():
            code, count = field[-1], int(field[:-1] or 1)
            size = struct.calcsize(code)
            pad = -at % size
            fmt += f"{pad}x{field}" if pad else field
            at += pad + count * size
        out.append(struct.Struct(fmt))
    return out


# a WorldObject: kind u8, id u32, position, velocity and covariance[4] as ten f64, confidence
# f32, last_seen i32 + u32
_WORLD_OBJECT = _layouts("B I 10d f i I")
# VisionObservations' elements (omni_msgs/GoalObservation, FlagObservation, ObjectObservation)
_GOAL_OBSERVATION = _layouts("B 4d ? ? f")
_FLAG_OBSERVATION = _layouts("B B 2d ? f f")
_OBJECT_OBSERVATION = _layouts("B 2d ? f f")
# omni_msgs/MotionStatus after its header: goal_id u32, status u8, distance and heading error,
# the reference Waypoint (x, y, theta, t)
_MOTION_STATUS = _layouts("I B 6d")
# omni_msgs/KickerHead: angle f64, charged bool, charge f32, ball_present and handler_on bool
_KICKER_HEAD = _layouts("d ? f ? ?")
_POSE_TWIST = struct.Struct("<49df")  # pose (7 f64), covariance (36), twist (6), a f32
_ROBOT_STATE = struct.Struct("<6df2B2xiI")  # after the name, 8-aligned: the rest of a RobotState


class _Writer:
    """Serialized fields, from offset ``start`` of the payload (counted from the end of the
    encapsulation header): each field aligned to its size counted from there, strings with
    their length (NUL included) and NUL, padding zero."""

    def __init__(self, start: int = 0) -> None:
        self.parts: list[bytes] = []
        self.size = start

    def add(self, data: bytes) -> _Writer:
        self.parts.append(data)
        self.size += len(data)
        return self

    def align(self, n: int) -> _Writer:
        return self.add(b"\0" * (-self.size % n))

    def u32(self, value: int) -> _Writer:
        pad = -self.size % 4
        self.parts.append(_PAD[pad] + _U32.pack(value))
        self.size += pad + 4
        return self

    def string(self, text: str) -> _Writer:
        """(One part per string, not three: a DiagnosticArray is some twenty strings.)"""
        data = text.encode()
        pad, n = -self.size % 4, len(data) + 1
        self.parts.append(b"".join((_PAD[pad], _U32.pack(n), data, b"\0")))
        self.size += pad + 4 + n
        return self

    def pack(self, layout: struct.Struct, *values: Any) -> _Writer:
        """``values`` as ``layout``, which starts here (its own padding included)."""
        return self.add(layout.pack(*values))

    def header(self, header: Any) -> _Writer:
        return self.add(_stamp(header)).string(header.frame_id)

    def world_object(self, o: Any) -> _Writer:
        p, v, t = o.position, o.velocity, o.last_seen
        return self.pack(_WORLD_OBJECT[self.size % 8], o.kind, o.id, p.x, p.y, p.z, v.x, v.y,
                         v.z, *o.covariance.tolist(), o.confidence, t.sec, t.nanosec)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def joint_state_head(frame_id: str, names: Sequence[str]) -> bytes:
    """``sensor_msgs/JointState``'s serialized fields between its stamp and its positions: the
    header's frame id, the ``names``, the count of positions (one per name) and their padding."""
    head = _Writer(8).string(frame_id).u32(len(names))  # after the stamp
    for name in names:
        head.string(name)
    return head.u32(len(names)).align(8).bytes()


def image_head(frame_id: str, height: int, width: int) -> bytes:
    """``sensor_msgs/Image``'s (rgb8) serialized fields between its stamp and its pixel bytes."""
    return (_Writer(8).string(frame_id).u32(height).u32(width).string("rgb8").add(b"\0")
            .u32(width * 3).u32(height * width * 3).bytes())


def serialized(head: bytes, stamp: TimeMsg, *rest: bytes | memoryview) -> bytes:
    """A serialized message: the encapsulation, the header's ``stamp``, the fixed ``head`` of
    :func:`joint_state_head` or :func:`image_head`, then the ``rest`` (the packed positions and
    the empty velocities and efforts; the pixel bytes)."""
    return b"".join((_PLAIN_LE, _STAMP.pack(stamp.sec, stamp.nanosec), head, *rest))


class CdrError(ValueError):
    """Bytes that are not a serialized message of the type read."""


class _Reader:
    def __init__(self, data: bytes | memoryview) -> None:
        self.data = data
        self.pos = 4

    def _need(self, n: int) -> None:
        if self.pos + n > len(self.data):
            raise CdrError(f"{len(self.data)} bytes end before offset {self.pos + n}")

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def u32(self) -> int:
        self.align(4)
        self._need(4)
        (value,) = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return int(value)

    def u8(self) -> int:
        self._need(1)
        value = self.data[self.pos]
        self.pos += 1
        return int(value)

    def boolean(self) -> bool:
        return self.u8() != 0

    def stamp(self) -> tuple[int, int]:
        self.align(4)  # a header's stamp is at offset 0: aligned already
        self._need(8)
        sec, nanosec = _STAMP.unpack_from(self.data, self.pos)
        self.pos += 8
        return int(sec), int(nanosec)

    def time(self) -> Any:
        """A ``builtin_interfaces/Time``."""
        return _time(*self.stamp())

    def unpack(self, layout: struct.Struct) -> tuple[Any, ...]:
        """``layout``'s values, which start here (its own padding included)."""
        self._need(layout.size)
        values = layout.unpack_from(self.data, self.pos)
        self.pos += layout.size
        return values

    def header(self) -> View:
        stamp = self.time()
        return View(stamp=stamp, frame_id=self.string())

    def world_object(self) -> View:
        """An ``omni_msgs/WorldObject``'s fields."""
        kind, ident, px, py, pz, vx, vy, vz, c0, c1, c2, c3, confidence, sec, nanosec = \
            self.unpack(_WORLD_OBJECT[(self.pos - 4) % 8])
        return View(kind=kind, id=ident, position=View(x=px, y=py, z=pz),
                    velocity=View(x=vx, y=vy, z=vz), covariance=(c0, c1, c2, c3),
                    confidence=confidence, last_seen=_time(sec, nanosec))

    def count(self, least_bytes: int) -> int:
        """A sequence's length, refused where its elements of ``least_bytes`` each could not
        fit in what is left (a garbled count would otherwise make a huge list)."""
        n = self.u32()
        if n * least_bytes > len(self.data) - self.pos:
            raise CdrError(f"{n} elements of at least {least_bytes} bytes in the "
                           f"{len(self.data) - self.pos} bytes left")
        return n

    def string(self) -> str:
        n = self.u32()
        self._need(n)
        if n < 1 or self.data[self.pos + n - 1] != 0:
            raise CdrError(f"a string of {n} bytes without its NUL at offset {self.pos}")
        text = bytes(self.data[self.pos:self.pos + n - 1]).decode("utf-8", "replace")
        self.pos += n
        return text

    def doubles(self, n: int) -> tuple[float, ...]:
        if n:
            self.align(8)
        self._need(8 * n)
        values = struct.unpack_from(f"<{n}d", self.data, self.pos)
        self.pos += 8 * n
        return values


def _plain(data: bytes | memoryview) -> bool:
    if len(data) < 4:
        raise CdrError(f"{len(data)} bytes: no encapsulation header")
    return bytes(data[:2]) == _PLAIN_LE[:2]


def _rclpy_read(data: bytes | memoryview, msg_type: Any) -> Any:
    try:
        return deserialize_message(bytes(data), msg_type)
    except Exception as err:  # rclpy raises its own errors for bytes it cannot read
        raise CdrError(f"not a {msg_type.__name__}: {err}") from None


def _message(data: Any, module: str, name: str) -> Any:
    """The message ``data`` is, or holds in another encapsulation than plain CDR (read by
    rclpy); None for plain CDR bytes, which the caller reads."""
    if not isinstance(data, (bytes, memoryview)):
        return data  # the message itself, from a publisher in this process
    if _plain(data):
        return None
    return _rclpy_read(data, getattr(importlib.import_module(module), name))


def joint_state(data: Any) -> tuple[tuple[int, int], list[str], tuple[float, ...]]:
    """``(stamp (sec, nanosec), names, positions)`` of a serialized ``sensor_msgs/JointState``
    (the header's frame id, the velocities and the efforts are skipped)."""
    msg = _message(data, "sensor_msgs.msg", "JointState")
    if msg is not None:
        return (msg.header.stamp.sec, msg.header.stamp.nanosec), list(msg.name), \
            tuple(msg.position)
    r = _Reader(data)
    stamp = r.stamp()
    r.string()  # frame id
    names = [r.string() for _ in range(r.count(5))]  # a name: its length and at least a NUL
    positions = r.doubles(r.u32())
    r.doubles(r.u32())  # velocities and efforts: not used, but the bytes must hold them
    r.doubles(r.u32())
    return stamp, names, positions


def motor_voltages(data: Any) -> tuple[tuple[int, int], tuple[float, float, float]]:
    """``(stamp (sec, nanosec), voltages)`` of a serialized ``omni_msgs/MotorVoltages``."""
    msg = _message(data, "omni_msgs.msg", "MotorVoltages")
    if msg is not None:
        v = msg.voltages
        return (msg.header.stamp.sec, msg.header.stamp.nanosec), (float(v[0]), float(v[1]),
                                                                    float(v[2]))
    r = _Reader(data)
    stamp = r.stamp()
    r.string()  # frame id
    a, b, c = r.doubles(3)
    return stamp, (a, b, c)


def _time(sec: int, nanosec: int) -> Any:
    t = TimeMsg()  # no arguments: the fast constructor
    t.sec, t.nanosec = sec, nanosec
    return t


def local_world(data: Any) -> Any:
    """The fields of a serialized ``omni_msgs/LocalWorld`` (module docstring), or the message
    (another encapsulation; or given the message)."""
    msg = _message(data, "omni_msgs.msg", "LocalWorld")
    if msg is not None:
        return msg
    r = _Reader(data)
    header = r.header()
    team, robot = r.string(), r.string()
    r.align(8)
    v = r.unpack(_POSE_TWIST)
    ball = r.world_object()
    ball_visible = r.boolean()
    obstacles = [r.world_object() for _ in range(r.count(_WORLD_OBJECT[0].size))]
    return View(header=header, team=team, robot=robot,
                pose=View(pose=View(position=View(x=v[0], y=v[1], z=v[2]),
                                    orientation=View(x=v[3], y=v[4], z=v[5], w=v[6])),
                          covariance=v[7:43]),
                velocity=View(linear=View(x=v[43], y=v[44], z=v[45]),
                              angular=View(x=v[46], y=v[47], z=v[48])),
                pose_confidence=v[49], ball=ball, ball_visible=ball_visible,
                obstacles=obstacles, has_ball=r.boolean())


def _robot_state(r: _Reader) -> View:
    """An ``omni_msgs/RobotState``'s fields."""
    name = r.string()
    r.align(8)
    x, y, theta, vx, vy, omega, confidence, active, has_ball, sec, nanosec = r.unpack(
        _ROBOT_STATE)
    return View(name=name, x=x, y=y, theta=theta, vx=vx, vy=vy, omega=omega,
                confidence=confidence, active=active != 0, has_ball=has_ball != 0,
                last_report=_time(sec, nanosec))


def team_world_model(data: Any) -> Any:
    """The fields of a serialized ``omni_msgs/TeamWorldModel`` (module docstring), or the
    message (another encapsulation; or given the message)."""
    msg = _message(data, "omni_msgs.msg", "TeamWorldModel")
    if msg is not None:
        return msg
    r = _Reader(data)
    header = r.header()
    team = r.string()
    robots = [_robot_state(r) for _ in range(r.count(5 + _ROBOT_STATE.size))]
    ball = r.world_object()
    ball_known = r.boolean()
    opponents = [r.world_object() for _ in range(r.count(_WORLD_OBJECT[0].size))]
    return View(header=header, team=team, robots=robots, ball=ball, ball_known=ball_known,
                opponents=opponents, possession=r.u8())


# -- writing whole messages ------------------------------------------------------------------
_F8 = np.dtype("<f8")


@functools.lru_cache(maxsize=256)
def _texts(*texts: str) -> bytes:
    """The strings that follow a header's stamp (the frame id, and a message's own strings
    right after it), serialized from offset 8, with the padding to the next offset of 8: built
    once per set of names (a robot's frame ids do not change)."""
    w = _Writer(8)
    for text in texts:
        w.string(text)
    return w.align(8).bytes()


def _doubles(values: Any, n: int) -> bytes:
    """A fixed array of ``n`` float64 (rosidl keeps it as a numpy array) as its bytes: one copy,
    where packing built ``n`` Python floats (the figures: :func:`writer`)."""
    if type(values) is np.ndarray:
        if values.dtype == _F8 and values.shape == (n,):
            return values.tobytes()
        if values.size == n and values.dtype.kind in "biuf":
            # Another shape or number type (set on the slot, or a (6, 6) covariance, which
            # rosidl's setter keeps): its values in row-major order, as ROS defines a
            # covariance. rclpy's conversion reads such an array past its rows (stride by
            # row: 0, 6, 12, ... then memory after it), so these bytes are the right ones.
            return values.astype(_F8).reshape(n).tobytes()
    return struct.pack(f"<{n}d", *values)  # anything else: struct.error unless n numbers


def _stamp(header: Any) -> bytes:
    """A header's stamp, the first 8 bytes of a message that starts with one."""
    return _STAMP.pack(header.stamp.sec, header.stamp.nanosec)


def _write_motor_voltages(msg: Any) -> bytes:
    h = msg.header
    return b"".join((_stamp(h), _texts(h.frame_id), _doubles(msg.voltages, 3)))


def _write_local_world(msg: Any) -> bytes:
    h = msg.header
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.velocity
    w = _Writer(8).add(_texts(h.frame_id, msg.team, msg.robot))
    w.pack(_POSE, p.x, p.y, p.z, q.x, q.y, q.z, q.w).add(_doubles(msg.pose.covariance, 36))
    w.pack(_TWIST_CONFIDENCE, t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y,
           t.angular.z, msg.pose_confidence)
    w.world_object(msg.ball).add(_BOOL[bool(msg.ball_visible)]).u32(len(msg.obstacles))
    for o in msg.obstacles:
        w.world_object(o)
    return _stamp(h) + w.add(_BOOL[bool(msg.has_ball)]).bytes()


def _write_team_world_model(msg: Any) -> bytes:
    w = _Writer().header(msg.header).string(msg.team).u32(len(msg.robots))
    for r in msg.robots:
        w.string(r.name).align(8).pack(_ROBOT_STATE, r.x, r.y, r.theta, r.vx, r.vy, r.omega,
                                       r.confidence, bool(r.active), bool(r.has_ball),
                                       r.last_report.sec, r.last_report.nanosec)
    w.world_object(msg.ball).add(_BOOL[bool(msg.ball_known)]).u32(len(msg.opponents))
    for o in msg.opponents:
        w.world_object(o)
    return w.add(_U8.pack(msg.possession)).bytes()


def _write_pose_with_covariance_stamped(msg: Any) -> bytes:
    h, p = msg.header, msg.pose
    q, o = p.pose.position, p.pose.orientation
    return b"".join((_stamp(h), _texts(h.frame_id), _POSE.pack(q.x, q.y, q.z, o.x, o.y, o.z, o.w),
                     _doubles(p.covariance, 36)))


def _write_odometry(msg: Any) -> bytes:
    h, p, t = msg.header, msg.pose, msg.twist
    q, o, v, w = p.pose.position, p.pose.orientation, t.twist.linear, t.twist.angular
    return b"".join((_stamp(h), _texts(h.frame_id, msg.child_frame_id),
                     _POSE.pack(q.x, q.y, q.z, o.x, o.y, o.z, o.w), _doubles(p.covariance, 36),
                     _TWIST.pack(v.x, v.y, v.z, w.x, w.y, w.z), _doubles(t.covariance, 36)))


def _write_vision_observations(msg: Any) -> bytes:
    w = _Writer().header(msg.header).u32(len(msg.goals))
    for g in msg.goals:
        w.pack(_GOAL_OBSERVATION[w.size % 8], g.goal, g.left_bearing, g.right_bearing,
               g.centre_bearing, g.distance, g.has_distance, g.occluded, g.confidence)
    w.u32(len(msg.flags))
    for f in msg.flags:
        w.pack(_FLAG_OBSERVATION[w.size % 8], f.flag, f.end, f.bearing, f.distance,
               f.has_distance, f.size, f.confidence)
    w.u32(len(msg.objects))
    for o in msg.objects:
        w.pack(_OBJECT_OBSERVATION[w.size % 8], o.kind, o.bearing, o.distance, o.has_distance,
               o.size, o.confidence)
    return w.bytes()


def _write_motion_status(msg: Any) -> bytes:
    r = msg.reference
    w = _Writer().header(msg.header)
    w.pack(_MOTION_STATUS[w.size % 8], msg.goal_id, msg.status, msg.distance_to_goal,
           msg.heading_error, r.x, r.y, r.theta, r.t)
    return w.string(msg.message).bytes()


def _write_kicker_state(msg: Any) -> bytes:
    w = _Writer().header(msg.header)
    heads = msg.heads
    if len(heads) != 3:  # rosidl checks it when the list is set, not on an append to it
        raise TypeError(f"KickerState.heads holds {len(heads)} heads, not 3")
    for k in heads:
        w.pack(_KICKER_HEAD[w.size % 8], k.angle, k.charged, k.charge, k.ball_present,
               k.handler_on)
    return w.add(_U8.pack(msg.ball_head)).u32(msg.kicks).u32(msg.last_request_id).bytes()


def _write_diagnostic_array(msg: Any) -> bytes:
    w = _Writer().header(msg.header).u32(len(msg.status))
    for st in msg.status:
        w.add(st.level).string(st.name).string(st.message).string(st.hardware_id)
        w.u32(len(st.values))
        for kv in st.values:
            w.string(kv.key).string(kv.value)
    return w.bytes()


def _write_joint_state(msg: Any) -> bytes:
    w = _Writer().header(msg.header).u32(len(msg.name))
    for name in msg.name:
        w.string(name)
    for values in (msg.position, msg.velocity, msg.effort):
        n = len(values)
        w.u32(n)
        if n:
            w.align(8).add(_doubles(values, n))
    return w.bytes()


def _write_ground_truth(msg: Any) -> bytes:
    w = _Writer().header(msg.header).align(8).add(_U64.pack(msg.tick)).u32(len(msg.robots))
    for r in msg.robots:
        w.string(r.team).string(r.robot).align(8).pack(_TWIST, r.x, r.y, r.theta, r.vx, r.vy,
                                                       r.omega)
    p, v = msg.ball_position, msg.ball_velocity
    return w.align(8).pack(_TWIST, p.x, p.y, p.z, v.x, v.y, v.z).bytes()


_POSE = struct.Struct("<7d")  # position, orientation (after them: a covariance's 36 f64)
_TWIST = struct.Struct("<6d")  # linear, angular
_TWIST_CONFIDENCE = struct.Struct("<6df")  # a LocalWorld's velocity and pose confidence
_U8 = struct.Struct("<B")
_BOOL = (b"\x00", b"\x01")
_WRITERS: dict[str, Any] = {
    "omni_msgs.msg._motor_voltages": _write_motor_voltages,
    "omni_msgs.msg._local_world": _write_local_world,
    "omni_msgs.msg._team_world_model": _write_team_world_model,
    "geometry_msgs.msg._pose_with_covariance_stamped": _write_pose_with_covariance_stamped,
    "nav_msgs.msg._odometry": _write_odometry,
    "omni_msgs.msg._vision_observations": _write_vision_observations,
    "omni_msgs.msg._motion_status": _write_motion_status,
    "omni_msgs.msg._kicker_state": _write_kicker_state,
    "diagnostic_msgs.msg._diagnostic_array": _write_diagnostic_array,
    "sensor_msgs.msg._joint_state": _write_joint_state,
    "omni_msgs.msg._ground_truth": _write_ground_truth,
}


@functools.cache
def writer(msg_type: Any) -> Callable[[Any], bytes] | None:
    """How this module writes messages of ``msg_type`` as CDR bytes, or None.

    The types: MotorVoltages, LocalWorld and TeamWorldModel, which go to other processes; and what
    only a recorder's tap or a process of their own serializes: a robot's 100 Hz
    ``nav_msgs/Odometry`` and ``geometry_msgs/PoseWithCovarianceStamped`` and its 30 Hz
    ``omni_msgs/VisionObservations``; and what a recorder's taps serialize of the rest, at a lower
    rate: control's ``omni_msgs/MotionStatus``, the ``omni_msgs/KickerState`` of the simulator and
    the kicker, and every node's ``diagnostic_msgs/DiagnosticArray`` (once a second, some twenty
    strings); and the simulator's ``omni_msgs/GroundTruth`` (100 Hz, to the match's runner) and
    ``sensor_msgs/JointState`` where it is a message (one process: the tap serializes it; a motor
    board's driver). Where this module writes a message its padding is zeros, where rclpy's is
    whatever was in memory: the same run records the same bytes, which ``omni-replay diff`` compares
    without decoding. rclpy's ``serialize_message`` builds its C message field by field first; warm,
    this machine, rclpy's against these: LocalWorld with 9 obstacles 42 / 20 us, TeamWorldModel 20 /
    11, MotorVoltages 4.3 / 1.0, Odometry 10.8 / 2.9, PoseWithCovarianceStamped 6.9 / 1.7,
    VisionObservations (1 goal, 2 flags, 4 objects) 13.2 / 7.5; MotionStatus 5.3 / 2.3, KickerState
    6.9 / 3.3, DiagnosticArray (one status, 8 values) 10.7 / 7.7, JointState (3 wheels) 23.7 / 8.2,
    GroundTruth (8 robots) 17.0 / 13.9 (another, slower hour). Cold, in a recorded 20 s match's taps
    (all the flushes of the 11 processes, per message): by rclpy MotionStatus 82, KickerState 86,
    DiagnosticArray 90 us where Odometry took 14.7 here; by these, in another hour where Odometry
    took 9.6, 15, 21 and 28 us. The fixed float64 arrays (covariances, voltages) go in as their
    numpy bytes and the strings after a header's stamp as bytes built once per set of names
    (:func:`_texts`): with both packed value by value, as before, the same run gave MotorVoltages
    2.3, Odometry 5.7, PoseWithCovarianceStamped 3.7 us. A value these writers cannot pack (an
    integer out of its field's range, a fixed array of another length) goes to rclpy, whose
    conversion says what is wrong with it."""
    write = _WRITERS.get(msg_type.__module__)
    if write is None:
        return None

    def to_bytes(msg: Any) -> bytes:
        try:
            return _PLAIN_LE + write(msg)
        except (struct.error, TypeError, AttributeError, UnicodeEncodeError):
            return bytes(serialize_message(msg))

    return to_bytes


def serialize(msg: Any) -> bytes:
    """``msg`` as CDR bytes: by :func:`writer`'s where it has one, else by rclpy."""
    write = writer(msg.__class__)
    return write(msg) if write is not None else bytes(serialize_message(msg))
