"""The motor-board serial protocol (``motor_board/PROTOCOL.md``): frames, messages, deframer.

Pure Python, no ROS. A frame on the wire is ``0x00 COBS(body) 0x00`` with::

    body = type:u8  seq:u16  length:u8  payload[length]  crc:u32      (little endian)

``crc`` is CRC-32 (IEEE 802.3, :func:`zlib.crc32`) over ``type .. payload``. The 0x00 delimiter
never occurs inside a COBS-encoded frame, so a receiver that lost sync (garbage, a cut frame)
finds the next frame at the next 0x00; the leading delimiter makes a frame whose trailing one
was hit by a bit error cost only itself, not the next frame too. :class:`Deframer` cuts a byte
stream into frames and checks each one (COBS, length, CRC, known type, payload size); anything
else is dropped and counted by reason in :attr:`Deframer.rejected`, never decoded into a message.

Messages are frozen dataclasses (:class:`Hello`, :class:`HelloAck`, :class:`Voltages`,
:class:`KickerCommand`, :class:`Status`); :func:`encode` makes a frame of one and
:func:`decode_body` checks and decodes one body.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar, TypeAlias

__all__ = [
    "MAX_PAYLOAD",
    "PROTOCOL_VERSION",
    "Deframer",
    "Fault",
    "FrameError",
    "Hello",
    "HelloAck",
    "KickAction",
    "KickerCommand",
    "Message",
    "SequenceCheck",
    "Status",
    "Voltages",
    "cobs_decode",
    "cobs_encode",
    "decode_body",
    "encode",
]

PROTOCOL_VERSION = 1
MAX_PAYLOAD = 200
"""Largest payload, bytes: a frame stays below 255 bytes, one COBS block."""
_HEAD = struct.Struct("<BHB")  # type, seq, length
_CRC = struct.Struct("<I")
_MAX_WIRE = 2 * (MAX_PAYLOAD + _HEAD.size + _CRC.size)  # longer runs between zeros are garbage


class FrameError(ValueError):
    """A frame or message that is refused; ``reason`` is the counter's key."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


# -- COBS (Cheshire & Baker, consistent overhead byte stuffing) ------------------------------
def cobs_encode(data: bytes) -> bytes:
    """``data`` with every 0x00 removed by COBS (the 0x00 delimiter is not added)."""
    out = bytearray()
    for block in data.split(b"\x00"):
        while len(block) >= 254:  # a code 0xFF block carries 254 bytes and no implied zero
            out += b"\xff" + block[:254]
            block = block[254:]
        out += bytes((len(block) + 1,)) + block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """The inverse of :func:`cobs_encode`; FrameError ``cobs`` when ``data`` is not COBS."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise FrameError("cobs", "zero byte inside a frame")
        end = i + code
        if end > n:
            raise FrameError("cobs", "block runs past the end of the frame")
        block = data[i + 1:end]
        if 0 in block:
            raise FrameError("cobs", "zero byte inside a frame")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


# -- messages ----------------------------------------------------------------------------------
class Fault:
    """Bits of :attr:`Status.faults`."""

    OVERCURRENT_1 = 1 << 0
    OVERCURRENT_2 = 1 << 1
    OVERCURRENT_3 = 1 << 2
    BATTERY_LOW = 1 << 3
    OVERTEMPERATURE = 1 << 4
    WATCHDOG = 1 << 5
    """Motors cut: no valid frame for the board's watchdog time (500 ms)."""
    KICKER = 1 << 6
    ENCODER = 1 << 7

    NAMES: ClassVar[dict[int, str]] = {
        OVERCURRENT_1: "overcurrent motor 1", OVERCURRENT_2: "overcurrent motor 2",
        OVERCURRENT_3: "overcurrent motor 3", BATTERY_LOW: "battery low",
        OVERTEMPERATURE: "overtemperature", WATCHDOG: "board watchdog: motors cut",
        KICKER: "kicker charger", ENCODER: "encoder"}

    @classmethod
    def names(cls, bits: int) -> list[str]:
        """The names of the set bits (unknown bits by number)."""
        out = [name for bit, name in cls.NAMES.items() if bits & bit]
        out += [f"bit {i}" for i in range(16) if bits & (1 << i) and (1 << i) not in cls.NAMES]
        return out


class KickAction:
    """:attr:`KickerCommand.action` values."""

    FIRE = 1
    HANDLER_ON = 2
    HANDLER_OFF = 3
    CHARGE_ON = 4
    CHARGE_OFF = 5
    ALL = (FIRE, HANDLER_ON, HANDLER_OFF, CHARGE_ON, CHARGE_OFF)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


@dataclass(frozen=True)
class Hello:
    """host -> board: open a session (the board answers :class:`HelloAck`)."""

    TYPE: ClassVar[int] = 0x01
    FORMAT: ClassVar[struct.Struct] = struct.Struct("<B")
    version: int = PROTOCOL_VERSION

    def fields(self) -> tuple[int | float, ...]:
        return (self.version,)


@dataclass(frozen=True)
class HelloAck:
    """board -> host: the board's protocol version and what it has."""

    TYPE: ClassVar[int] = 0x81
    FORMAT: ClassVar[struct.Struct] = struct.Struct("<BIHf")
    version: int
    encoder_counts: int
    """Passive-wheel encoder counts per revolution."""
    status_rate: int
    """Status frames per second, Hz."""
    u_max: float
    """Largest motor voltage the board applies, V."""

    def fields(self) -> tuple[int | float, ...]:
        return (self.version, self.encoder_counts, self.status_rate, self.u_max)

    def check(self) -> None:
        if self.encoder_counts < 1 or self.status_rate < 1 or not (
                _finite(self.u_max) and self.u_max > 0.0):
            raise FrameError("bad value", "hello-ack with no counts, no rate or no u_max")


@dataclass(frozen=True)
class Voltages:
    """host -> board: the three drive-motor voltages, V (eq. 30's u_1..u_3)."""

    TYPE: ClassVar[int] = 0x02
    FORMAT: ClassVar[struct.Struct] = struct.Struct("<fffB")
    WATCHDOG_ZERO: ClassVar[int] = 1
    """``flags`` bit: zeros sent by the host watchdog (no command for 150 ms)."""
    u1: float
    u2: float
    u3: float
    flags: int = 0

    def fields(self) -> tuple[int | float, ...]:
        return (self.u1, self.u2, self.u3, self.flags)

    def check(self) -> None:
        if not _finite(self.u1, self.u2, self.u3):
            raise FrameError("bad value", "non-finite voltage")

    @property
    def voltages(self) -> tuple[float, float, float]:
        return (self.u1, self.u2, self.u3)


@dataclass(frozen=True)
class KickerCommand:
    """host -> board: fire, charge or set the ball handler of one head (0, 1, 2)."""

    TYPE: ClassVar[int] = 0x03
    FORMAT: ClassVar[struct.Struct] = struct.Struct("<BBH")
    head: int
    action: int
    power: int = 0
    """Kick strength in 1/1000 (0 .. 1000): the coil's pulse length is linear in it."""

    def fields(self) -> tuple[int | float, ...]:
        return (self.head, self.action, self.power)

    def check(self) -> None:
        if self.head > 2 or self.action not in KickAction.ALL or self.power > 1000:
            raise FrameError("bad value", "kicker command head/action/power out of range")


@dataclass(frozen=True)
class Status:
    """board -> host, at ``status_rate``: everything the board senses."""

    TYPE: ClassVar[int] = 0x82
    FORMAT: ClassVar[struct.Struct] = struct.Struct("<QiiiHHHBBHHBIHhhh")
    board_time_us: int
    """Board clock, microseconds since its start."""
    enc1: int
    enc2: int
    enc3: int
    """Passive-wheel encoder counts (int32, wrapping)."""
    cap1: int
    cap2: int
    cap3: int
    """Kicker capacitor voltages, 0.1 V."""
    ball: int
    """Bit i: ball-handler sensor of head i sees the ball."""
    handlers: int
    """Bit i: ball handler of head i on."""
    battery_mv: int
    """Battery voltage, mV."""
    faults: int
    """:class:`Fault` bits."""
    watchdog: int
    """1 while the board's watchdog has cut the motors, else 0."""
    kicks: int
    """Coils fired since start."""
    ack_seq: int
    """Sequence number of the newest valid voltages frame taken (round-trip measure)."""
    applied1: int
    applied2: int
    applied3: int
    """Voltages applied to the motors now, 10 mV."""

    def fields(self) -> tuple[int | float, ...]:
        return (self.board_time_us, self.enc1, self.enc2, self.enc3, self.cap1, self.cap2,
                self.cap3, self.ball, self.handlers, self.battery_mv, self.faults,
                self.watchdog, self.kicks, self.ack_seq, self.applied1, self.applied2,
                self.applied3)

    def check(self) -> None:
        if self.ball > 7 or self.handlers > 7 or self.watchdog > 1:
            raise FrameError("bad value", "status bit fields out of range")

    @property
    def encoders(self) -> tuple[int, int, int]:
        return (self.enc1, self.enc2, self.enc3)

    @property
    def capacitors(self) -> tuple[float, float, float]:
        """Capacitor voltages, V."""
        return (self.cap1 / 10.0, self.cap2 / 10.0, self.cap3 / 10.0)

    @property
    def applied(self) -> tuple[float, float, float]:
        """Voltages applied to the motors, V."""
        return (self.applied1 / 100.0, self.applied2 / 100.0, self.applied3 / 100.0)


Message: TypeAlias = Hello | HelloAck | Voltages | KickerCommand | Status
_TYPES: dict[int, type[Message]] = {c.TYPE: c for c in (Hello, HelloAck, Voltages,
                                                        KickerCommand, Status)}


def encode(msg: Message, seq: int) -> bytes:
    """The wire frame of ``msg`` with sequence number ``seq`` (mod 2^16), delimiter included.

    Raises FrameError (``bad value``) for a message its receiver would refuse (a NaN voltage),
    and ``struct.error`` for a field that does not fit its wire type.
    """
    check = getattr(msg, "check", None)
    if check is not None:
        check()
    payload = msg.FORMAT.pack(*msg.fields())
    body = _HEAD.pack(msg.TYPE, seq & 0xFFFF, len(payload)) + payload
    body += _CRC.pack(zlib.crc32(body))
    return b"\x00" + cobs_encode(body) + b"\x00"


def decode_body(body: bytes) -> tuple[int, Message]:
    """``(seq, message)`` of one de-stuffed frame body; FrameError with the reason if refused."""
    if len(body) < _HEAD.size + _CRC.size:
        raise FrameError("short", f"{len(body)} bytes")
    (crc,) = _CRC.unpack_from(body, len(body) - _CRC.size)
    if zlib.crc32(body[:-_CRC.size]) != crc:
        raise FrameError("crc")
    kind, seq, length = _HEAD.unpack_from(body)
    if length != len(body) - _HEAD.size - _CRC.size:
        raise FrameError("length", f"header says {length}")
    cls = _TYPES.get(kind)
    if cls is None:
        raise FrameError("unknown type", f"0x{kind:02x}")
    if length != cls.FORMAT.size:
        raise FrameError("payload size", f"{cls.__name__} needs {cls.FORMAT.size}, got {length}")
    msg = cls(*cls.FORMAT.unpack_from(body, _HEAD.size))
    check = getattr(msg, "check", None)
    if check is not None:
        check()
    return seq, msg


class Deframer:
    """Bytes in, checked ``(seq, message)`` out; resynchronises at every 0x00 delimiter.

    :attr:`rejected` counts refused frames by reason (``cobs``, ``short``, ``crc``, ``length``,
    ``unknown type``, ``payload size``, ``bad value``, ``overlong``); :attr:`frames` counts the
    accepted ones. The bytes before the first delimiter after a (re)start may be the tail of a
    frame cut by the connection: call :meth:`reset` when a port is (re)opened.
    """

    def __init__(self) -> None:
        self.rejected: Counter[str] = Counter()
        self.frames = 0
        self._buf = bytearray()
        self._overlong = False

    def reset(self) -> None:
        """Drop a partial frame (the port was closed or reopened)."""
        self._buf.clear()
        self._overlong = False

    def feed(self, data: bytes) -> Iterator[tuple[int, Message]]:
        """Every valid message completed by ``data``, in order."""
        start = 0
        while True:
            end = data.find(b"\x00", start)
            if end < 0:
                self._buf += data[start:]
                if len(self._buf) > _MAX_WIRE:  # no delimiter for too long: garbage
                    self._buf.clear()
                    self._overlong = True
                return
            self._buf += data[start:end]
            start = end + 1
            chunk = bytes(self._buf)
            overlong = self._overlong or len(chunk) > _MAX_WIRE
            self._buf.clear()
            self._overlong = False
            if overlong:
                self.rejected["overlong"] += 1
                continue
            if not chunk:  # back-to-back delimiters: a sender may pad with zeros
                continue
            try:
                result = decode_body(cobs_decode(chunk))
            except FrameError as err:
                self.rejected[err.reason] += 1
                continue
            self.frames += 1
            yield result


@dataclass
class SequenceCheck:
    """Counts frames a receiver did not get (gaps in ``seq``) and repeated or old ones."""

    last: int | None = None
    lost: int = 0
    stale: int = 0

    def accept(self, seq: int) -> bool:
        """True for a new frame; False (counted as stale) for a repeated or older one."""
        if self.last is not None:
            step = (seq - self.last) & 0xFFFF
            if step == 0 or step > 0x8000:
                self.stale += 1
                return False
            self.lost += step - 1
        self.last = seq
        return True

    def reset(self) -> None:
        self.last = None
