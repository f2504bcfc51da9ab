"""The motor-board protocol: round trips; every bit flip, cut or run of garbage is refused and
counted, never decoded; the deframer finds the next frame after garbage."""

from __future__ import annotations

import math
import struct
import zlib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motor_board import protocol as p

F32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
U8, U16, U32 = (st.integers(0, 2**n - 1) for n in (8, 16, 32))
I32 = st.integers(-(2**31), 2**31 - 1)

#: no deadline: a loaded machine makes single examples slow, which is no failure of the protocol
LENIENT = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])

MESSAGES = st.one_of(
    st.builds(p.Hello, U8),
    st.builds(p.HelloAck, U8, st.integers(1, 2**32 - 1), st.integers(1, 2**16 - 1),
              st.floats(0.5, 1000.0, width=32)),
    st.builds(p.Voltages, F32, F32, F32, U8),
    st.builds(p.KickerCommand, st.integers(0, 2), st.sampled_from(p.KickAction.ALL),
              st.integers(0, 1000)),
    st.builds(p.Status, st.integers(0, 2**64 - 1), I32, I32, I32, U16, U16, U16,
              st.integers(0, 7), st.integers(0, 7), U16, U16, st.integers(0, 1), U32, U16,
              st.integers(-(2**15), 2**15 - 1), st.integers(-(2**15), 2**15 - 1),
              st.integers(-(2**15), 2**15 - 1)),
)


def _framed(body: bytes) -> bytes:
    """A frame around ``body`` with a correct CRC (to get past the CRC check on purpose)."""
    return p.cobs_encode(body + struct.pack("<I", zlib.crc32(body))) + b"\x00"


def _decode_all(stream: bytes) -> tuple[list[tuple[int, p.Message]], p.Deframer]:
    d = p.Deframer()
    return list(d.feed(stream)), d


@LENIENT
@given(MESSAGES, U16)
def test_round_trip(msg: p.Message, seq: int) -> None:
    frame = p.encode(msg, seq)
    assert frame[0] == frame[-1] == 0 and b"\x00" not in frame[1:-1]
    got, d = _decode_all(frame)
    assert got == [(seq, msg)]
    assert d.frames == 1 and not d.rejected


@LENIENT
@given(st.lists(st.tuples(MESSAGES, U16), max_size=8), st.integers(1, 64))
def test_a_stream_cut_anywhere_gives_the_same_messages(items: list[tuple[p.Message, int]],
                                                       chunk: int) -> None:
    stream = b"".join(p.encode(m, s) for m, s in items)
    d = p.Deframer()
    got = [r for i in range(0, len(stream), chunk) for r in d.feed(stream[i:i + chunk])]
    assert got == [(s, m) for m, s in items]


@LENIENT
@given(MESSAGES, U16, st.data())
def test_any_bit_flip_is_refused_and_counted(msg: p.Message, seq: int,
                                             data: st.DataObject) -> None:
    frame = bytearray(p.encode(msg, seq))
    bit = data.draw(st.integers(0, 8 * len(frame) - 1))
    frame[bit // 8] ^= 1 << (bit % 8)
    # a following good frame shows the deframer resynchronised
    got, d = _decode_all(bytes(frame) + p.encode(p.Hello(), 7))
    assert got == [(7, p.Hello())]
    assert sum(d.rejected.values()) >= 1, "the flipped frame was not counted"


@LENIENT
@given(MESSAGES, U16, st.data())
def test_any_truncation_is_refused_and_counted(msg: p.Message, seq: int,
                                               data: st.DataObject) -> None:
    frame = p.encode(msg, seq)  # 0x00, COBS bytes, 0x00; at least one COBS byte is lost
    if data.draw(st.booleans()):
        part = frame[:data.draw(st.integers(2, len(frame) - 2))] + b"\x00"
    else:
        part = frame[data.draw(st.integers(2, len(frame) - 2)):]
    got, d = _decode_all(part + p.encode(p.Hello(), 9))
    assert got == [(9, p.Hello())]
    assert sum(d.rejected.values()) == 1


@settings(LENIENT, max_examples=300)
@given(st.binary(min_size=1, max_size=600))
def test_garbage_never_decodes(junk: bytes) -> None:
    got, d = _decode_all(junk + b"\x00" + p.encode(p.Hello(), 3))
    assert got == [(3, p.Hello())]
    assert d.frames == 1


def test_rejects_are_counted_by_reason() -> None:
    good = p.encode(p.Voltages(1.0, 2.0, 3.0), 5)
    body = p.cobs_decode(good[1:-1])
    bad_crc = p.cobs_encode(body[:-1] + bytes([body[-1] ^ 0xFF])) + b"\x00"
    assert good[0] == 0
    unknown = bytearray(body[:-4])
    unknown[0] = 0x55
    unknown_frame = _framed(bytes(unknown))
    _got, d = _decode_all(bad_crc + b"\x05\x01\x00" + unknown_frame + b"\xff" * 2000 + b"\x00")
    assert d.rejected["crc"] == 1
    assert d.rejected["unknown type"] == 1
    assert d.rejected["overlong"] == 1
    assert d.rejected["cobs"] + d.rejected["short"] == 1


def test_nan_voltages_cannot_be_encoded_nor_decoded() -> None:
    with pytest.raises(p.FrameError, match="bad value"):
        p.encode(p.Voltages(math.nan, 0.0, 0.0), 1)
    payload = struct.pack("<fffB", math.inf, 0.0, 0.0, 0)
    head = struct.pack("<BHB", p.Voltages.TYPE, 1, len(payload)) + payload
    frame = _framed(head)
    got, d = _decode_all(frame)
    assert got == [] and d.rejected["bad value"] == 1


def test_sequence_check_counts_gaps_and_stale_frames() -> None:
    s = p.SequenceCheck()
    assert s.accept(65534) and s.accept(65535) and s.accept(2)  # wraps; 0 and 1 lost
    assert s.lost == 2
    assert not s.accept(2) and not s.accept(1)
    assert s.stale == 2


def test_cobs_long_runs() -> None:
    for data in (b"", b"\x00", b"\x11" * 253, b"\x11" * 254, b"\x11" * 600, b"\x00" * 300):
        enc = p.cobs_encode(data)
        assert b"\x00" not in enc
        assert p.cobs_decode(enc) == data


def test_fault_names() -> None:
    assert p.Fault.names(p.Fault.WATCHDOG | p.Fault.BATTERY_LOW | 1 << 12) == [
        "battery low", "board watchdog: motors cut", "bit 12"]
