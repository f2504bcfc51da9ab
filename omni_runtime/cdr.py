"""Reading the two messages of the 100 Hz lockstep loop straight from their CDR bytes.

Each tick every robot's odometry takes a ``sensor_msgs/JointState`` from the simulator (or the
motor board), and the simulator takes a ``omni_msgs/MotorVoltages`` from every robot's control:
1,600 messages per sim second in a 4v4 match, each in another process. rclpy's take turns each
into a Python message (rcl's deserialization, then ``convert_to_py`` field by field). Measured
on this machine, one JointState a 2 ms apart (cold caches, as in a match): 125 us of the reader's
main thread for the message against 50-60 us for the bytes. These readers subscribe raw and read
the few fields they use here.

The layout is plain CDR as rmw_fastrtps writes it (XCDR1, little endian: encapsulation
``00 01 00 00``), each primitive aligned to its size counted from the end of the 4-byte
encapsulation header, strings as a u32 length (NUL included) then the bytes and NUL, sequences as
a u32 count then the elements. Bytes in any other encapsulation are handed to rclpy's
``deserialize_message``; bytes that do not hold the message raise :class:`CdrError` (the caller
rejects them, as it rejects a malformed message).
"""

from __future__ import annotations

import struct
from typing import Any

from rclpy.serialization import deserialize_message

__all__ = ["CdrError", "joint_state", "motor_voltages"]

_PLAIN_LE = b"\x00\x01"
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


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
    return bytes(data[:2]) == _PLAIN_LE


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
