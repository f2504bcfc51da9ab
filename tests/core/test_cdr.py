"""omni_runtime.cdr reads what rclpy writes: JointState, MotorVoltages, LocalWorld and
TeamWorldModel from their bytes, and the same from the messages themselves; and what it writes
(those with a writer here) rclpy reads as it reads its own."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from omni_msgs.msg import (
    FlagObservation,
    GoalObservation,
    GroundTruth,
    GroundTruthRobot,
    KickerHead,
    KickerState,
    LocalWorld,
    MotionStatus,
    MotorVoltages,
    ObjectObservation,
    RobotState,
    TeamWorldModel,
    VisionObservations,
    WorldObject,
)
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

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


def _text(rng: np.random.Generator) -> str:
    return "".join(rng.choice(list("abcé€0/_"), int(rng.integers(0, 9))))


def _world_object(rng: np.random.Generator) -> WorldObject:
    o = WorldObject(kind=int(rng.integers(0, 256)), id=int(rng.integers(0, 2**32)))
    o.position.x, o.position.y, o.position.z = (float(v) for v in rng.normal(0, 5, 3))
    o.velocity.x, o.velocity.y, o.velocity.z = (float(v) for v in rng.normal(0, 2, 3))
    o.covariance = [float(v) for v in rng.normal(0, 1, 4)]
    o.confidence = float(rng.random())
    o.last_seen.sec, o.last_seen.nanosec = int(rng.integers(-2**31, 2**31)), \
        int(rng.integers(0, 10**9))
    return o


def _local_world(rng: np.random.Generator) -> LocalWorld:
    m = LocalWorld(team=_text(rng), robot=_text(rng), pose_confidence=float(rng.random()),
                   ball_visible=bool(rng.random() < 0.5), has_ball=bool(rng.random() < 0.5))
    m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), \
        int(rng.integers(0, 10**9))
    m.header.frame_id = _text(rng)
    p = m.pose.pose
    p.position.x, p.position.y, p.position.z = (float(v) for v in rng.normal(0, 5, 3))
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = \
        (float(v) for v in rng.normal(0, 1, 4))
    m.pose.covariance = [float(v) for v in rng.normal(0, 1, 36)]
    t = m.velocity
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = \
        (float(v) for v in rng.normal(0, 1, 6))
    m.ball = _world_object(rng)
    m.obstacles = [_world_object(rng) for _ in range(int(rng.integers(0, 12)))]
    return m


def _team_world_model(rng: np.random.Generator) -> TeamWorldModel:
    m = TeamWorldModel(team=_text(rng), ball_known=bool(rng.random() < 0.5),
                       possession=int(rng.integers(0, 256)))
    m.header.stamp.sec = int(rng.integers(0, 2**31))
    m.header.frame_id = _text(rng)
    for _ in range(int(rng.integers(0, 6))):
        x, y, th, vx, vy, w = (float(v) for v in rng.normal(0, 3, 6))
        r = RobotState(name=_text(rng), x=x, y=y, theta=th, vx=vx, vy=vy, omega=w,
                       confidence=float(rng.random()), active=bool(rng.random() < 0.5),
                       has_ball=bool(rng.random() < 0.5))
        r.last_report.nanosec = int(rng.integers(0, 10**9))
        m.robots.append(r)
    m.ball = _world_object(rng)
    m.opponents = [_world_object(rng) for _ in range(int(rng.integers(0, 8)))]
    return m


def _pose(rng: np.random.Generator, p: Any) -> None:
    """A random pose with covariance into ``p`` (a ``geometry_msgs/PoseWithCovariance``)."""
    q = p.pose
    q.position.x, q.position.y, q.position.z = (float(v) for v in rng.normal(0, 5, 3))
    q.orientation.x, q.orientation.y, q.orientation.z, q.orientation.w = \
        (float(v) for v in rng.normal(0, 1, 4))
    p.covariance = [float(v) for v in rng.normal(0, 1, 36)]


def _pose_stamped(rng: np.random.Generator) -> PoseWithCovarianceStamped:
    m = PoseWithCovarianceStamped()
    m.header.stamp.sec, m.header.frame_id = int(rng.integers(-2**31, 2**31)), _text(rng)
    _pose(rng, m.pose)
    return m


def _odometry(rng: np.random.Generator) -> Odometry:
    m = Odometry(child_frame_id=_text(rng))
    m.header.stamp.nanosec, m.header.frame_id = int(rng.integers(0, 10**9)), _text(rng)
    _pose(rng, m.pose)
    t = m.twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = \
        (float(v) for v in rng.normal(0, 1, 6))
    m.twist.covariance = [float(v) for v in rng.normal(0, 1, 36)]
    return m


def _observations(rng: np.random.Generator) -> VisionObservations:
    m = VisionObservations()
    m.header.stamp.sec, m.header.frame_id = int(rng.integers(0, 2**31)), _text(rng)

    def f64(n: int) -> list[float]:
        return [float(v) for v in rng.normal(0, 3, n)]

    def flag() -> bool:
        return bool(rng.random() < 0.5)

    for _ in range(int(rng.integers(0, 3))):
        a, b, c, d = f64(4)
        m.goals.append(GoalObservation(goal=int(rng.integers(0, 256)), left_bearing=a,
                                       right_bearing=b, centre_bearing=c, distance=d,
                                       has_distance=flag(), occluded=flag(),
                                       confidence=float(rng.random())))
    for _ in range(int(rng.integers(0, 5))):
        a, b, c = f64(3)
        m.flags.append(FlagObservation(flag=int(rng.integers(0, 256)),
                                       end=int(rng.integers(0, 256)), bearing=a, distance=b,
                                       has_distance=flag(), size=c,
                                       confidence=float(rng.random())))
    for _ in range(int(rng.integers(0, 9))):
        a, b, c = f64(3)
        m.objects.append(ObjectObservation(kind=int(rng.integers(0, 256)), bearing=a,
                                           distance=b, has_distance=flag(), size=c,
                                           confidence=float(rng.random())))
    return m


def _motion_status(rng: np.random.Generator) -> MotionStatus:
    m = MotionStatus(goal_id=int(rng.integers(0, 2**32)), status=int(rng.integers(0, 256)),
                     message=_text(rng) * int(rng.integers(0, 3)))
    m.header.stamp.sec, m.header.frame_id = int(rng.integers(-2**31, 2**31)), _text(rng)
    m.distance_to_goal, m.heading_error, m.reference.x, m.reference.y, m.reference.theta, \
        m.reference.t = (float(v) for v in rng.normal(0, 3, 6))
    return m


def _kicker_state(rng: np.random.Generator) -> KickerState:
    m = KickerState(ball_head=int(rng.integers(0, 256)), kicks=int(rng.integers(0, 2**32)),
                    last_request_id=int(rng.integers(0, 2**32)))
    m.header.stamp.nanosec, m.header.frame_id = int(rng.integers(0, 10**9)), _text(rng)
    m.heads = [KickerHead(angle=float(rng.normal()), charged=bool(rng.random() < 0.5),
                          charge=float(rng.random()), ball_present=bool(rng.random() < 0.5),
                          handler_on=bool(rng.random() < 0.5)) for _ in range(3)]
    return m


def _diagnostics(rng: np.random.Generator) -> DiagnosticArray:
    m = DiagnosticArray()
    m.header.stamp.sec, m.header.frame_id = int(rng.integers(0, 2**31)), _text(rng)
    for _ in range(int(rng.integers(0, 4))):
        m.status.append(DiagnosticStatus(
            level=bytes([int(rng.integers(0, 4))]), name=_text(rng), message=_text(rng),
            hardware_id=_text(rng), values=[KeyValue(key=_text(rng), value=_text(rng))
                                            for _ in range(int(rng.integers(0, 12)))]))
    return m


def _ground_truth(rng: np.random.Generator) -> GroundTruth:
    m = GroundTruth(tick=int(rng.integers(0, 2**63)))
    m.header.stamp.sec, m.header.frame_id = int(rng.integers(0, 2**31)), _text(rng)
    for _ in range(int(rng.integers(0, 9))):
        x, y, th, vx, vy, w = (float(v) for v in rng.normal(0, 3, 6))
        m.robots.append(GroundTruthRobot(team=_text(rng), robot=_text(rng), x=x, y=y, theta=th,
                                         vx=vx, vy=vy, omega=w))
    p, v = m.ball_position, m.ball_velocity
    p.x, p.y, p.z, v.x, v.y, v.z = (float(v) for v in rng.normal(0, 2, 6))
    return m


def _same_fields(view: Any, msg: Any, path: str = "msg") -> None:
    """Every field of ``msg`` (a message as rclpy reads it) is in ``view`` under its name with
    the same value; sequences and arrays element by element."""
    for name in msg.get_fields_and_field_types():
        want, got = getattr(msg, name), getattr(view, name)
        if hasattr(want, "get_fields_and_field_types"):
            _same_fields(got, want, f"{path}.{name}")
        elif isinstance(want, list) and want and hasattr(want[0], "get_fields_and_field_types"):
            assert len(got) == len(want), f"{path}.{name}"
            for i, (g, w) in enumerate(zip(got, want, strict=True)):
                _same_fields(g, w, f"{path}.{name}[{i}]")
        elif isinstance(want, (list, tuple, np.ndarray)) or type(want).__name__ == "array":
            assert list(got) == list(want), f"{path}.{name}: {got} != {want}"
        else:
            assert type(got) is type(want) and got == want, f"{path}.{name}: {got!r} != {want!r}"


@pytest.mark.parametrize("make, read, msg_type", [
    (_local_world, cdr.local_world, LocalWorld),
    (_team_world_model, cdr.team_world_model, TeamWorldModel)])
def test_world_models_read_back_as_rclpy_reads_them(make: Any, read: Any, msg_type: Any) -> None:
    rng = np.random.default_rng(6)
    for _ in range(200):
        data = serialize_message(make(rng))
        view = read(data)
        _same_fields(view, deserialize_message(data, msg_type))
        # the header's stamp is a real Time: an outgoing message takes it
        assert type(view.header.stamp).__name__ == "Time"
    m = make(rng)
    assert read(m) is m  # the message itself, from a publisher in the process


def test_the_message_itself_reads_as_its_bytes() -> None:
    rng = np.random.default_rng(7)
    m = _joint_state(rng)
    assert cdr.joint_state(m) == cdr.joint_state(serialize_message(m))
    v = MotorVoltages(voltages=[1.0, -2.5, 3.0])
    v.header.stamp.sec = 9
    assert cdr.motor_voltages(v) == cdr.motor_voltages(serialize_message(v)) == \
        ((9, 0), (1.0, -2.5, 3.0))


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
    rng = np.random.default_rng(8)
    lw, twm = _local_world(rng), _team_world_model(rng)
    lw.obstacles, twm.opponents = [*lw.obstacles[:2], _world_object(rng)], [_world_object(rng)]
    twm.robots = [RobotState(name="r1")]
    for data, read in ((whole, cdr.joint_state), (v, cdr.motor_voltages),
                       (serialize_message(lw), cdr.local_world),
                       (serialize_message(twm), cdr.team_world_model)):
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
        junk = b"\x00\x01\x00\x00" + rng.integers(0, 256, int(rng.integers(0, 400)),
                                                   dtype=np.uint8).tobytes()
        for read in (cdr.joint_state, cdr.motor_voltages, cdr.local_world,
                     cdr.team_world_model):
            _reads(read, junk)  # read or CdrError; any other exception fails the test


def test_another_encapsulation_goes_to_rclpy() -> None:
    m = JointState(name=["odo1"], position=[4.5])
    data = bytearray(serialize_message(m))
    data[1] = 0x00  # CDR_BE: rclpy's deserializer, which cannot read these bytes either
    with pytest.raises(cdr.CdrError, match="not a JointState"):
        cdr.joint_state(bytes(data))


@pytest.mark.parametrize("make, msg_type", [(_local_world, LocalWorld),
                                            (_team_world_model, TeamWorldModel),
                                            (_odometry, Odometry),
                                            (_pose_stamped, PoseWithCovarianceStamped),
                                            (_observations, VisionObservations),
                                            (_motion_status, MotionStatus),
                                            (_kicker_state, KickerState),
                                            (_diagnostics, DiagnosticArray),
                                            (_joint_state, JointState),
                                            (_ground_truth, GroundTruth)])
def test_messages_written_here_read_back_as_rclpy_wrote_them(make: Any,
                                                                  msg_type: Any) -> None:
    rng = np.random.default_rng(9)
    assert cdr.writer(msg_type) is not None
    for _ in range(200):
        m = make(rng)
        data = cdr.serialize(m)
        assert deserialize_message(data, msg_type) == \
            deserialize_message(serialize_message(m), msg_type)
        assert cdr.serialize(deserialize_message(data, msg_type)) == data  # and stays so


def test_voltages_written_here_and_what_cannot_be_written_goes_to_rclpy() -> None:
    v = MotorVoltages(voltages=[1.5, float("nan"), -12.0])
    v.header.stamp.sec, v.header.frame_id = 3, "cyan/r1/base_link"
    stamp, volts = cdr.motor_voltages(cdr.serialize(v))
    assert stamp == (3, 0) and str(volts) == "(1.5, nan, -12.0)"
    # a kind out of uint8's range: not packed here (struct refuses it) but by rclpy, which
    # does with it what it does (keeps the low byte)
    m = _local_world(np.random.default_rng(10))
    m.ball.kind = 300
    got = deserialize_message(cdr.serialize(m), LocalWorld)
    assert got == deserialize_message(serialize_message(m), LocalWorld)
    assert got.ball.kind == 300 % 256
    assert cdr.writer(String) is None  # every other type: rclpy's
    text = String(data="a")
    assert deserialize_message(cdr.serialize(text), String) == text


def test_a_covariance_not_kept_as_36_doubles_is_written_row_major() -> None:
    """The writers copy a covariance's numpy bytes as they are only when it is the flat float64
    array rosidl keeps; an array of another shape or type (a (6, 6) one, which rosidl's setter
    keeps, or one set on the slot) goes as its values in row-major order. rclpy's own write of
    the (6, 6) array is not that (it reads the array past its rows), so the rest of the message
    is checked against rclpy's write of a flat copy."""
    m = _odometry(np.random.default_rng(11))
    m.pose.covariance = np.arange(36.0).reshape(6, 6)  # rosidl's setter keeps the shape
    assert m.pose.covariance.shape == (6, 6)
    got = deserialize_message(cdr.serialize(m), Odometry)
    assert list(got.pose.covariance) == [float(v) for v in range(36)]
    m.pose.covariance = np.arange(36.0)
    assert got == deserialize_message(serialize_message(m), Odometry)
    p = _pose_stamped(np.random.default_rng(12))
    p.pose._covariance = np.arange(36, dtype=np.float32)
    got_pose = deserialize_message(cdr.serialize(p), PoseWithCovarianceStamped)
    assert list(got_pose.pose.covariance) == [float(v) for v in range(36)]
    v = MotorVoltages()
    v._voltages = np.array([1, 2, 3], dtype=np.int64)
    assert cdr.motor_voltages(cdr.serialize(v))[1] == (1.0, 2.0, 3.0)
