"""The simulator's sensor messages built as CDR bytes, and the 100 Hz loop's read from them.

Each tick every robot's odometry takes a ``sensor_msgs/JointState`` from the simulator (or the
motor board), and the simulator takes a ``omni_msgs/MotorVoltages`` from every robot's control:
1,600 messages per sim second in a 4v4 match, each in another process. rclpy's take turns each
into a Python message (rcl's deserialization, then ``convert_to_py`` field by field). Measured
on this machine, one JointState a 2 ms apart (cold caches, as in a match): 125 us of the reader's
main thread for the message against 50-60 us for the bytes. These readers subscribe raw and read
the few fields they use here.

Writing (the simulator): the fixed fields of a robot's JointState and Image after their stamp
are built once (:func:`joint_state_head`, :func:`image_head`); each tick's message is the
encapsulation, the stamp, that head and the values (:func:`serialized`), the pixels copied once.

The layout is plain CDR as rmw_fastrtps writes it (XCDR1, little endian: encapsulation
``00 01 00 00``), each primitive aligned to its size counted from the end of the 4-byte
encapsulation header, strings as a u32 length (NUL included) then the bytes and NUL, sequences as
a u32 count then the elements. Bytes in any other encapsulation are handed to rclpy's
``deserialize_message``; bytes that do not hold the message raise :class:`CdrError` (the caller
rejects them, as it rejects a malformed message).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.serialization import deserialize_message

__all__ = ["CdrError", "image_head", "joint_state", "joint_state_head", "motor_voltages",
           "serialized"]

_PLAIN_LE = b"\x00\x01\x00\x00"
"""Encapsulation header of a serialized message: plain CDR, little endian (as rmw_fastrtps)."""
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class _Head:
    """The fixed fields of a serialized message after its stamp, built once: each field aligned
    to its size counted from the end of the encapsulation header, strings with their length
    (NUL included) and NUL, padding zero. The stamp (sec, nanosec: 8 bytes) comes first, so the
    head starts at offset 8."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 8

    def add(self, data: bytes) -> _Head:
        self.parts.append(data)
        self.size += len(data)
        return self

    def align(self, n: int) -> _Head:
        return self.add(b"\0" * (-self.size % n))

    def u32(self, value: int) -> _Head:
        return self.align(4).add(_U32.pack(value))

    def string(self, text: str) -> _Head:
        data = text.encode() + b"\0"
        return self.u32(len(data)).add(data)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def joint_state_head(frame_id: str, names: Sequence[str]) -> bytes:
    """``sensor_msgs/JointState``'s serialized fields between its stamp and its positions: the
    header's frame id, the ``names``, the count of positions (one per name) and their padding."""
    head = _Head().string(frame_id).u32(len(names))
    for name in names:
        head.string(name)
    return head.u32(len(names)).align(8).bytes()


def image_head(frame_id: str, height: int, width: int) -> bytes:
    """``sensor_msgs/Image``'s (rgb8) serialized fields between its stamp and its pixel bytes."""
    return (_Head().string(frame_id).u32(height).u32(width).string("rgb8").add(b"\0")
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

    def stamp(self) -> tuple[int, int]:
        self._need(8)  # at offset 0: aligned
        sec, nanosec = _STAMP.unpack_from(self.data, self.pos)
        self.pos += 8
        return int(sec), int(nanosec)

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


def joint_state(data: bytes | memoryview) -> tuple[tuple[int, int], list[str], tuple[float, ...]]:
    """``(stamp (sec, nanosec), names, positions)`` of a serialized ``sensor_msgs/JointState``
    (the header's frame id, the velocities and the efforts are skipped)."""
    if not _plain(data):
        from sensor_msgs.msg import JointState

        msg: Any = _rclpy_read(data, JointState)
        return (msg.header.stamp.sec, msg.header.stamp.nanosec), list(msg.name), \
            tuple(msg.position)
    r = _Reader(data)
    stamp = r.stamp()
    r.string()  # frame id
    count = r.u32()
    if count > len(data):
        raise CdrError(f"{count} joint names in {len(data)} bytes")
    names = [r.string() for _ in range(count)]
    positions = r.doubles(r.u32())
    r.doubles(r.u32())  # velocities and efforts: not used, but the bytes must hold them
    r.doubles(r.u32())
    return stamp, names, positions


def motor_voltages(data: bytes | memoryview) -> tuple[tuple[int, int], tuple[float, float, float]]:
    """``(stamp (sec, nanosec), voltages)`` of a serialized ``omni_msgs/MotorVoltages``."""
    if not _plain(data):
        from omni_msgs.msg import MotorVoltages

        msg: Any = _rclpy_read(data, MotorVoltages)
        v = msg.voltages
        return (msg.header.stamp.sec, msg.header.stamp.nanosec), (float(v[0]), float(v[1]),
                                                                    float(v[2]))
    r = _Reader(data)
    stamp = r.stamp()
    r.string()  # frame id
    a, b, c = r.doubles(3)
    return stamp, (a, b, c)
