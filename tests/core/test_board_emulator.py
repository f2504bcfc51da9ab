"""Board emulator (firmware on a given time) and the host link over a real pseudo-terminal, no DDS:
the eq. 15 robot under the applied voltages, encoders that odometry turns back into the pose,
capacitors, battery, the 500 ms board watchdog, the 150 ms host watchdog, NaN never sent,
unplug and replug."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import serial

from motor_board import protocol as p
from motor_board.emulator import BoardConfig, BoardEmulator, PtyBoard
from motor_board.link import BoardLink, LinkConfig
from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams
from omni_kinematics.odometry import PassiveOdometry


def _drive(board: BoardEmulator, u: tuple[float, float, float], t0: float, t1: float,
           seq0: int = 1, period: float = 0.01) -> int:
    """Voltages frames every ``period`` from t0 to t1 (board time); the next seq."""
    seq, t = seq0, t0
    while t < t1 - 1e-9:
        board.receive(seq, p.Voltages(*u), t)
        seq, t = seq + 1, t + period
    return seq


def _session(board: BoardEmulator, now: float = 0.0) -> None:
    (ack,) = board.receive(0, p.Hello(), now)
    assert isinstance(ack, p.HelloAck) and ack.version == p.PROTOCOL_VERSION


def test_robot_follows_the_dynamics_model_and_the_watchdog_cuts_at_500_ms() -> None:
    robot = RobotParams()
    board = BoardEmulator(robot, (0.5, -1.0, 0.3))
    _session(board)
    u = (0.0, 6.0, -6.0)
    seq = _drive(board, u, 0.0, 1.0)
    board.advance(3.0)
    # the model by itself: 0.99 s of u (last frame at 0.99 s), then 0.5 s more, then coasting
    ref = OmniDynamics(robot, 0.5, -1.0, 0.3)
    ref.step(u, 0.99 + 0.5)
    ref.step((0.0, 0.0, 0.0), 3.0 - 1.49)
    assert board.cut_at == pytest.approx(1.49, abs=1e-9)
    assert board.truth[:3] == pytest.approx((ref.x, ref.y, ref.theta), abs=1e-9)
    st = board.status()
    assert st.watchdog == 1 and st.faults & p.Fault.WATCHDOG and st.applied == (0.0, 0.0, 0.0)
    # a valid frame brings the motors back
    board.receive(seq, p.Voltages(1.0, 1.0, 1.0), 3.0)
    assert not board.cut and board.status().applied == (1.0, 1.0, 1.0)


def test_encoder_counts_give_the_true_pose_through_passive_odometry() -> None:
    robot = RobotParams()
    board = BoardEmulator(robot, config=BoardConfig(encoder_counts=8192))
    _session(board)
    odo = PassiveOdometry(robot)
    seq, t = 1, 0.0
    for k in range(300):  # a curve: translation and rotation together
        u = (3.0 + 4.0 * math.sin(k / 40.0), -5.0, 4.0)
        board.receive(seq, p.Voltages(*u), t)
        seq, t = seq + 1, t + 0.01
        board.advance(t)
        st = board.status()
        pose = odo.update([c * 2.0 * math.pi / 8192 for c in st.encoders])
    x, y, th = board.truth[:3]
    assert math.hypot(x, y) > 0.3, "the robot did not move"
    assert pose[0] == pytest.approx(x, abs=0.005) and pose[1] == pytest.approx(y, abs=0.005)
    assert math.remainder(pose[2] - th, 2 * math.pi) == pytest.approx(0.0, abs=0.01)


def test_capacitors_charge_fire_and_stop_charging() -> None:
    board = BoardEmulator()
    _session(board)
    board.advance(1.0)
    assert board.status().capacitors[0] == pytest.approx(200.0, abs=0.1)
    board.advance(2.5)
    assert board.status().capacitors == (400.0, 400.0, 400.0)
    board.receive(1, p.KickerCommand(1, p.KickAction.FIRE, 750), 2.5)
    board.receive(2, p.KickerCommand(2, p.KickAction.CHARGE_OFF), 2.5)
    board.receive(3, p.KickerCommand(2, p.KickAction.FIRE, 1000), 2.5)
    board.receive(4, p.KickerCommand(0, p.KickAction.HANDLER_ON), 2.5)
    st = board.status()
    assert st.kicks == 2 and st.capacitors == (400.0, 100.0, 0.0) and st.handlers == 1
    board.advance(3.0)
    assert board.status().capacitors[2] == 0.0 and board.status().capacitors[1] > 100.0
    board.receive(5, p.KickerCommand(2, p.KickAction.FIRE, 1000), 3.0)  # empty: no kick
    assert board.status().kicks == 2


def test_frames_before_hello_and_repeated_frames_are_refused_and_hello_stops_the_motors() -> None:
    board = BoardEmulator()
    board.receive(1, p.Voltages(5.0, 5.0, 5.0), 0.0)
    assert board.rejected["no session (hello first)"] == 1 and board.applied == (0, 0, 0)
    _session(board, 0.1)
    board.receive(1, p.Voltages(5.0, 5.0, 5.0), 0.1)
    board.receive(1, p.Voltages(9.0, 9.0, 9.0), 0.1)
    assert board.rejected["stale sequence"] == 1 and board.applied == (5.0, 5.0, 5.0)
    _session(board, 0.2)  # a host greeting again holds zeros: so does the board
    assert board.applied == (0.0, 0.0, 0.0) and board.status().applied == (0.0, 0.0, 0.0)


def test_battery_drains_under_load_and_raises_battery_low() -> None:
    board = BoardEmulator(config=BoardConfig(battery_capacity=20.0))
    _session(board)
    v0 = board.status().battery_mv
    _drive(board, (20.0, 20.0, 20.0), 0.0, 0.45)
    board.advance(0.45)
    assert board.status().battery_mv < v0
    _drive(board, (20.0, 20.0, 20.0), 0.45, 3.0, seq0=100)
    assert board.status().faults & p.Fault.BATTERY_LOW


# -- the link over a pseudo-terminal ---------------------------------------------------------
class FakeClock:
    """A clock the test moves; the board thread reads it."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[PtyBoard, Callable[[], float]]]:
    clock = FakeClock()
    server = PtyBoard(BoardEmulator(now=clock()), tmp_path / "board", clock=clock)
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    yield server, clock
    server.close()
    thread.join(timeout=2.0)


def _until(cond: Callable[[], bool], what: str, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.002)


def _running_link(server: PtyBoard, clock: FakeClock) -> BoardLink:
    link = BoardLink(LinkConfig(port=str(server.link), read_timeout=0.01, u_max=24.0,
                                reconnect_period=0.05))
    assert link.connect(clock())

    def running() -> bool:
        link.read(clock)
        return link.state == "running"

    _until(running, "the handshake")
    assert link.board is not None and link.board.encoder_counts == 4096
    return link


def _received(server: PtyBoard, n: int) -> list[tuple[float, tuple[float, float, float], int]]:
    _until(lambda: len(server.board.received) >= n, f"{n} voltages frames at the board")
    with server.lock:
        return list(server.board.received)


def test_host_watchdog_zeroes_150_ms_after_the_last_command_in_board_time(
        served: tuple[PtyBoard, FakeClock]) -> None:
    server, clock = served
    link = _running_link(server, clock)
    for k in range(10):  # 100 Hz commands, the board reading each at the same fake time
        link.send_voltages([4.0, -4.0, 4.0], clock())
        _received(server, k + 1)
        clock.t += 0.01
        link.watchdog(clock())
    last = _received(server, 10)[-1][0]
    sent = link.sent
    while link.sent == sent:  # step the clock until the watchdog speaks
        clock.t += 0.001
        link.watchdog(clock())
        assert clock.t < 101.0, "no zeros within 0.9 s"
    t_zero, u_zero, flags = _received(server, 11)[10]
    assert u_zero == (0.0, 0.0, 0.0) and flags == p.Voltages.WATCHDOG_ZERO
    assert 0.15 - 1e-6 <= t_zero - last <= 0.15 + 0.0011 + 1e-6
    # zeros keep coming (keepalive), so the board's own watchdog does not trip
    for _ in range(80):
        clock.t += 0.01
        link.watchdog(clock())
        link.read(clock)  # the board's statuses keep the link from calling it silent
    _until(lambda: len(server.board.received) >= 20, "keepalive zeros")
    with server.lock:
        server.board.advance(clock())
        assert not server.board.cut


def test_nan_is_never_sent_and_big_voltages_are_clipped(
        served: tuple[PtyBoard, FakeClock]) -> None:
    server, clock = served
    link = _running_link(server, clock)
    link.send_voltages([math.nan, 1.0, 1.0], clock())
    link.send_voltages([1.0, math.inf, 1.0], clock())
    link.send_voltages([100.0, -100.0, 3.0], clock())
    got = [u for _t, u, _f in _received(server, 3)]
    assert got == [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (24.0, -24.0, 3.0)]
    assert link.rejected["non-finite or malformed voltages (zeros sent)"] == 2
    assert link.rejected["voltages beyond u_max (clipped)"] == 1


def test_unplug_closes_the_link_and_replug_reconnects(
        served: tuple[PtyBoard, FakeClock]) -> None:
    server, clock = served
    link = _running_link(server, clock)
    link.send_voltages([2.0, 2.0, 2.0], clock())
    server.unplug()

    def lost() -> bool:
        link.read(clock)
        return link.state == "closed"

    _until(lost, "the link to notice the unplug")
    assert link.disconnects == 1 and "port lost" in link.error
    assert link.last_voltages == (0.0, 0.0, 0.0) and link.zeroed
    clock.t += 0.06  # past the reconnect period
    assert not link.connect(clock()), "the port is gone; opening must fail"
    assert "cannot open" in link.error
    server.plug()

    def back() -> bool:
        clock.t += 0.06  # past the reconnect period
        link.connect(clock())
        link.read(clock)
        return link.state == "running"

    _until(back, "the link to reconnect")
    assert link.connects == 2
    link.send_voltages([1.0, 1.0, 1.0], clock())
    _until(lambda: any(u == (1.0, 1.0, 1.0) for _t, u, _f in server.board.received),
           "a command after the replug")


class _TimeoutPort:
    """A port that writes everything and then raises pyserial's write timeout, as pyserial does
    when the writing thread was descheduled past write_timeout."""

    def __init__(self) -> None:
        self.rx = bytearray()
        self.written = bytearray()
        self.closed = False

    @property
    def in_waiting(self) -> int:
        return len(self.rx)

    def reset_input_buffer(self) -> None:
        pass

    def read(self, n: int) -> bytes:
        out, self.rx[:] = bytes(self.rx[:n]), self.rx[n:]
        return out

    def write(self, data: bytes) -> int:
        self.written += data
        raise serial.SerialTimeoutException("Write timeout")

    def close(self) -> None:
        self.closed = True


def test_a_write_timeout_keeps_the_port_and_the_sequence_moves_on() -> None:
    port = _TimeoutPort()
    link = BoardLink(LinkConfig(), open_port=lambda _cfg: port)
    assert link.connect(0.0)  # says hello: the write "times out"
    port.rx += p.encode(p.HelloAck(p.PROTOCOL_VERSION, 4096, 100, 24.0), 0)
    assert link.read(lambda: 0.01) == [] and link.state == "running"
    assert not link.send_voltages([1.0, 2.0, 3.0], 0.02)
    assert link.connected and not port.closed and link.disconnects == 0
    assert link.rejected["write timeouts (port kept)"] == 2
    frames = list(p.Deframer().feed(bytes(port.written)))
    assert [(seq, type(m).__name__) for seq, m in frames] == [(0, "Hello"), (1, "Voltages")]
