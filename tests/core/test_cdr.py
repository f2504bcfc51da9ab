"""omni_runtime.cdr reads what rclpy writes: JointState and MotorVoltages from their bytes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from omni_msgs.msg import MotorVoltages
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from omni_runtime import cdr


def _joint_state(rng: np.random.Generator) -> JointState:
    m = JointState()
    m.header.stamp.sec = int(rng.integers(-2**31, 2**31))
    m.header.stamp.nanosec = int(rng.integers(0, 10**9))
    m.header.frame_id = "x" * int(rng.integers(0, 9))
    n = int(rng.integers(0, 6))
    m.name = ["é" * int(rng.integers(0, 4)) + f"odo{i}" for i in range(n)]
    m.position = [float(v) for v in rng.normal(0, 100, n)]
    if rng.random() < 0.5:
        m.velocity = [float(v) for v in rng.normal(0, 1, n)]
        m.effort = [float(v) for v in rng.normal(0, 1, int(rng.integers(0, 3)))]
    return m


def test_joint_states_read_back_as_rclpy_wrote_them() -> None:
    rng = np.random.default_rng(3)
    for _ in range(300):
        m = _joint_state(rng)
        stamp, names, positions = cdr.joint_state(serialize_message(m))
        assert stamp == (m.header.stamp.sec, m.header.stamp.nanosec)
        assert names == list(m.name)
        assert positions == tuple(m.position)


def test_motor_voltages_read_back_as_rclpy_wrote_them() -> None:
    rng = np.random.default_rng(4)
    for _ in range(300):
        m = MotorVoltages()
        m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), \
            int(rng.integers(0, 10**9))
        m.header.frame_id = "f" * int(rng.integers(0, 12))
        m.voltages = [float(v) for v in rng.normal(0, 12, 3)]
        stamp, volts = cdr.motor_voltages(serialize_message(m))
        assert stamp == (m.header.stamp.sec, m.header.stamp.nanosec)
        assert volts == tuple(m.voltages)
    nan = MotorVoltages(voltages=[float("nan"), 1.0, float("inf")])
    assert [str(v) for v in cdr.motor_voltages(serialize_message(nan))[1]] == \
        ["nan", "1.0", "inf"]  # read as they are: the caller refuses them


def _reads(read: Any, data: bytes) -> bool:
    try:
        read(data)
    except cdr.CdrError:
        return False
    return True


def test_cut_or_garbled_bytes_raise_cdr_error_never_anything_else() -> None:
    m = JointState(name=["odo1", "odo2", "odo3"], position=[1.0, 2.0, 3.0])
    m.header.frame_id = "cyan/r1/base_link"
    whole = serialize_message(m)
    v = serialize_message(MotorVoltages(voltages=[1.0, 2.0, 3.0]))
    for data, read in ((whole, cdr.joint_state), (v, cdr.motor_voltages)):
        # rmw pads the bytes at the end (up to 8 here): every cut short of the message's
        # last field raises, the shortest complete one reads as the whole
        end = next(cut for cut in range(len(data) + 1) if _reads(read, data[:cut]))
        assert len(data) - 8 <= end <= len(data)
        assert read(data[:end]) == read(data)
        for cut in range(end):
            with pytest.raises(cdr.CdrError):
                read(data[:cut])
    # a count far beyond the bytes, a string without its NUL
    huge = bytearray(whole)
    huge[12 + 4 + 20 - 4:12 + 4 + 20] = (10**6).to_bytes(4, "little")  # the names' count
    with pytest.raises(cdr.CdrError):
        cdr.joint_state(bytes(huge))
    no_nul = bytearray(whole)
    no_nul[12 + 4 + len("cyan/r1/base_link")] = ord("!")
    with pytest.raises(cdr.CdrError):
        cdr.joint_state(bytes(no_nul))
    rng = np.random.default_rng(5)
    for _ in range(500):  # random bytes behind a valid encapsulation header
        junk = b"\x00\x01\x00\x00" + rng.integers(0, 256, int(rng.integers(0, 80)),
                                                   dtype=np.uint8).tobytes()
        for read in (cdr.joint_state, cdr.motor_voltages):
            _reads(read, junk)  # read or CdrError; any other exception fails the test


def test_another_encapsulation_goes_to_rclpy() -> None:
    m = JointState(name=["odo1"], position=[4.5])
    data = bytearray(serialize_message(m))
    data[1] = 0x00  # CDR_BE: rclpy's deserializer, which cannot read these bytes either
    with pytest.raises(cdr.CdrError, match="not a JointState"):
        cdr.joint_state(bytes(data))
