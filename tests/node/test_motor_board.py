"""Motor-board driver node against the board emulator over real pseudo-terminals.

The sim bridge's per-robot flows (voltages and kicker commands in; encoders and kicker state out);
corrupted frames injected by a relay between driver and board are refused, counted on
/diagnostics and never forwarded; the host watchdog zeroes 150 ms after the last command
(measured in board time); the board cuts its motors 500 ms after the driver is gone; unplugging
the port gives a diagnostic ERROR and zero output, plugging it back a new session.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import random
import select
import threading
import time
import tty
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from omni_msgs.msg import KickerCommand, KickerState, MotorVoltages
from sensor_msgs.msg import JointState

from motor_board import protocol as p
from motor_board.emulator import BoardEmulator, PtyBoard
from motor_board.node import MotorBoardNode
from omni_runtime import qos
from omni_runtime.params import ParameterError
from omni_runtime.testing import RosHarness

NS = "/cyan/r1"
COUNTS = 4096


@pytest.fixture
def board(tmp_path: Path) -> Iterator[PtyBoard]:
    server = PtyBoard(BoardEmulator(), tmp_path / "board")
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    yield server
    server.close()
    thread.join(timeout=2.0)


def _driver(ros: RosHarness, port: Path | str, **params: object) -> MotorBoardNode:
    return ros.add_node(MotorBoardNode, "motor_board", namespace=NS,
                        parameter_overrides={"port": str(port), "reconnect_period": 0.1,
                                             **params})


def _running(ros: RosHarness, board: PtyBoard) -> tuple[MotorBoardNode, object]:
    """A driver on ``board`` past its handshake, and a publisher of its commands."""
    driver = _driver(ros, board.link)  # type: ignore[arg-type]
    volts = ros.publisher(MotorVoltages, f"{NS}/motor_voltages", qos.COMMAND)
    ros.wait_for_subscribers(volts)
    ros.spin_until(lambda: driver.link.state == "running", what="the handshake")
    return driver, volts


def _diagnostics(ros: RosHarness) -> tuple[object, Callable[[], DiagnosticStatus | None]]:
    inbox = ros.subscribe(DiagnosticArray, "/diagnostics", qos.STATE)

    def last() -> DiagnosticStatus | None:
        mine = [s for m in inbox.messages for s in m.status
                if s.name == f"{NS}/motor_board"]
        return mine[-1] if mine else None

    return inbox, last


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _command(pub: object, u: tuple[float, float, float]) -> None:
    msg = MotorVoltages(voltages=[float(v) for v in u])
    msg.header.frame_id = "cyan/r1/base_link"
    pub.publish(msg)  # type: ignore[attr-defined]


def _received(board: PtyBoard) -> list[tuple[float, tuple[float, float, float], int]]:
    with board.lock:
        return list(board.board.received)


def _drive_for(ros: RosHarness, pub: object, u: tuple[float, float, float], n: int) -> None:
    for _ in range(n):
        _command(pub, u)
        ros.spin_for(0.01)


def test_the_sim_bridge_flows_over_the_board(ros: RosHarness, board: PtyBoard) -> None:
    driver = _driver(ros, board.link)  # type: ignore[arg-type]
    joints = ros.subscribe(JointState, f"{NS}/joint_states", qos.SENSOR)
    kicker = ros.subscribe(KickerState, f"{NS}/kicker_state", qos.STATE)
    volts = ros.publisher(MotorVoltages, f"{NS}/motor_voltages", qos.COMMAND)
    kick = ros.publisher(KickerCommand, f"{NS}/kicker_command", qos.COMMAND)
    ros.wait_for_subscribers(volts)
    joints.wait_count(5, timeout=10.0)
    assert driver.link.state == "running"
    u = (5.0, 5.0, 5.0)  # a pure rotation, counter-clockwise
    _drive_for(ros, volts, u, 50)
    assert any(r[1] == u for r in _received(board)), "no command reached the board"
    js = joints.messages[-1]
    assert list(js.name) == ["odo1", "odo2", "odo3"] and js.header.frame_id == "cyan/r1/base_link"
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in joints.messages]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert all(v > 0.0 for v in js.velocity), "wheel rates of the wrong sign"
    with board.lock:
        omega = board.board.truth[5]
        angles = board.board.angles.copy()
    assert omega > 0.5, "the robot does not turn counter-clockwise"
    # the wheels' angles, counter-clockwise positive, as the board counted them: the joint state
    # is older than the board's angles now (by its way here), never ahead; that they are its
    # counts exactly is asserted by the corrupted-frames test below
    assert all(0.0 < p <= a + 2.0 * math.pi / COUNTS for a, p in zip(angles, js.position,
                                                                     strict=True))
    ros.spin_until(lambda: bool(kicker.messages) and all(
        h.charge > 0.1 for h in kicker.messages[-1].heads), what="capacitors charging")
    cmd = KickerCommand(head=1, action=KickerCommand.HANDLER_ON)
    kick.publish(cmd)
    kick.publish(KickerCommand(head=2, action=KickerCommand.KICK, power=0.5))
    kicker.wait(lambda m: m.heads[1].handler_on and m.kicks == 1, what="handler on, one kick")
    assert [round(h.angle, 6) for h in kicker.messages[-1].heads] == [
        0.0, round(2 * math.pi / 3, 6), round(4 * math.pi / 3, 6)]
    kick.publish(KickerCommand(head=7, action=KickerCommand.KICK, power=0.5))
    ros.spin_until(lambda: driver.rejections.total() == 1, what="head 7 refused")


def test_host_watchdog_zeroes_after_150_ms_and_nan_is_never_sent(
        ros: RosHarness, board: PtyBoard) -> None:
    driver, volts = _running(ros, board)
    _drive_for(ros, volts, (3.0, -3.0, 1.0), 20)
    _command(volts, (math.nan, 1.0, 1.0))
    ros.spin_until(lambda: driver.rejections["non-finite voltages (zeros sent)"] == 1,
                   what="the NaN command")
    time.sleep(0.6)  # commands stop, and the executor stands still: the zeros come regardless
    got = _received(board)
    last = max(i for i, r in enumerate(got) if r[2] == 0)
    assert got[last][1] == (0.0, 0.0, 0.0), "the NaN command must go out as zeros"
    assert (3.0, -3.0, 1.0) in [r[1] for r in got[:last]]
    zeros = [r for r in got[last + 1:] if r[2] == p.Voltages.WATCHDOG_ZERO]
    assert zeros and all(r[1] == (0.0, 0.0, 0.0) for r in zeros)
    # board time between the last command and the zeros. The board stamps a frame when its
    # thread reads it, late by up to tens of ms on a loaded machine, so the bounds allow for
    # that; the exact 150 ms is asserted on a clock the test controls (test_board_emulator.py).
    gap = zeros[0][0] - got[last][0]
    assert 0.15 - 0.1 <= gap <= 0.15 + 0.2, f"zeros came {gap:.3f} s after the last command"
    assert all(math.isfinite(v) for r in got for v in r[1])
    with board.lock:
        assert not board.board.cut, "the keepalive zeros must keep the board's watchdog quiet"
    assert driver.rejections["non-finite voltages (zeros sent)"] == 1
    assert driver.link.rejected["non-finite or malformed voltages (zeros sent)"] == 1


def test_board_cuts_its_motors_500_ms_after_the_driver_is_gone(
        ros: RosHarness, board: PtyBoard) -> None:
    driver, volts = _running(ros, board)
    _drive_for(ros, volts, (6.0, 6.0, 6.0), 30)
    ros.remove_node(driver)  # the host dies: no more frames at all
    ros.spin_until(lambda: board.board.cut, timeout=5.0, what="the board watchdog")
    with board.lock:
        last = board.board.received[-1][0]
        cut_at = board.board.cut_at
        st = board.board.status()
    assert cut_at is not None and cut_at - last == pytest.approx(0.5, abs=1e-6)
    assert st.applied == (0.0, 0.0, 0.0) and st.watchdog == 1 and st.faults & p.Fault.WATCHDOG


class CorruptingRelay:
    """A pseudo-terminal between driver and board that corrupts what passes, both ways."""

    def __init__(self, upstream: Path, link: Path, seed: int, rate: float) -> None:
        self.rng = random.Random(seed)
        self.rate = rate
        self.up = os.open(str(upstream), os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.up)
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        link.symlink_to(os.ttyname(self._slave))
        self.corrupted = {"to board": 0, "to host": 0}
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _mangle(self, data: bytes, way: str) -> bytes:
        if not data or self.rng.random() > self.rate:
            return data
        self.corrupted[way] += 1
        kind = self.rng.choice(("flip", "truncate", "garbage"))
        buf = bytearray(data)
        i = self.rng.randrange(len(buf))
        if kind == "flip":
            buf[i] ^= 1 << self.rng.randrange(8)
        elif kind == "truncate":
            del buf[i:i + self.rng.randint(1, 12)]
        else:
            buf[i:i] = bytes(self.rng.randrange(256) for _ in range(self.rng.randint(1, 40)))
        return bytes(buf)

    def _run(self) -> None:
        while not self._stop:
            ready, _, _ = select.select([self.up, self.master], [], [], 0.05)
            for fd in ready:
                try:
                    data = os.read(fd, 64)
                except OSError:
                    continue
                if fd == self.master:
                    os.write(self.up, self._mangle(data, "to board"))
                else:
                    os.write(self.master, self._mangle(data, "to host"))

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2.0)
        for fd in (self.up, self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def test_corrupted_frames_are_refused_counted_and_never_forwarded(
        ros: RosHarness, tmp_path: Path) -> None:
    sent_status: list[tuple[int, int, int]] = []

    def record(frame: bytes) -> bytes:  # what the board sends, before the relay touches it
        for _seq, msg in p.Deframer().feed(frame):
            if isinstance(msg, p.Status):
                sent_status.append(msg.encoders)
        return frame

    server = PtyBoard(BoardEmulator(), tmp_path / "board")
    thread = threading.Thread(target=server.serve, kwargs={"corrupt": record}, daemon=True)
    thread.start()
    relay = CorruptingRelay(tmp_path / "board", tmp_path / "relayed", seed=5, rate=0.15)
    try:
        driver = _driver(ros, tmp_path / "relayed")
        joints = ros.subscribe(JointState, f"{NS}/joint_states", qos.SENSOR)
        volts = ros.publisher(MotorVoltages, f"{NS}/motor_voltages", qos.COMMAND)
        _inbox, diag = _diagnostics(ros)
        ros.wait_for_subscribers(volts)
        ros.spin_until(lambda: driver.link.state == "running", timeout=20.0,
                       what="the handshake through the relay")
        commanded = set()
        for k in range(150):
            u = (0.02 * k, -0.01 * k, 1.0 + 0.001 * k)
            commanded.add(tuple(float(np.float32(v)) for v in u))
            _command(volts, u)
            ros.spin_for(0.01)
        ros.spin_for(1.2)
        assert relay.corrupted["to board"] > 5 and relay.corrupted["to host"] > 5
        # the board took only frames the driver sent: commands or the watchdog's zeros
        got = _received(server)
        assert len(got) > 50
        for _t, u, flags in got:
            assert u in commanded or (u == (0.0, 0.0, 0.0) and flags in (0, 1)), u
        with server.lock:
            assert sum(server.deframer.rejected.values()) > 0
        # the driver published only statuses the board sent
        per_turn = COUNTS / (2.0 * math.pi)
        sent = set(sent_status)
        published = [tuple(round(a * per_turn) for a in m.position) for m in joints.messages]
        assert len(published) > 50
        unwrapped_ok = [t for t in published if t in sent]
        assert len(unwrapped_ok) == len(published), "a joint state no board frame carried"
        rejected = {k: v for k, v in driver.link.counters().items()}
        assert sum(v for k, v in rejected.items() if k.startswith("frame ")) > 0, rejected
        ros.spin_until(lambda: diag() is not None and any(
            k.startswith("link rejected: frame ") and int(v) > 0 for k, v in _values(
                diag()).items()),
            what="frame rejects on /diagnostics")
    finally:
        relay.close()
        server.close()
        thread.join(timeout=2.0)


def test_unplug_reports_error_zeroes_and_reconnects(ros: RosHarness, board: PtyBoard) -> None:
    driver = _driver(ros, board.link)  # type: ignore[arg-type]
    joints = ros.subscribe(JointState, f"{NS}/joint_states", qos.SENSOR)
    volts = ros.publisher(MotorVoltages, f"{NS}/motor_voltages", qos.COMMAND)
    _inbox, diag = _diagnostics(ros)
    ros.wait_for_subscribers(volts)
    ros.spin_until(lambda: driver.link.state == "running", what="the handshake")
    _drive_for(ros, volts, (2.0, 2.0, 2.0), 20)
    board.unplug()
    ros.spin_until(lambda: (d := diag()) is not None and d.level == DiagnosticStatus.ERROR,
                   timeout=5.0, what="a diagnostic ERROR after the unplug")
    status = diag()
    assert status is not None and _values(status)["link"] == "closed"
    assert driver.link.last_voltages == (0.0, 0.0, 0.0) and driver.link.zeroed
    n = len(joints.messages)
    ros.spin_for(0.3)
    assert len(joints.messages) <= n + 1, "encoders kept coming from an unplugged board"
    board.plug()
    ros.spin_until(lambda: driver.link.state == "running", timeout=5.0, what="the reconnect")
    assert driver.link.connects == 2 and driver.link.disconnects == 1
    joints.wait(lambda m: len(joints.messages) > n + 5, what="encoders after the replug")
    with board.lock:
        before = len(board.board.received)
    _drive_for(ros, volts, (1.0, 1.0, 1.0), 10)
    assert any(r[1] == (1.0, 1.0, 1.0) for r in list(board.board.received)[before:])
    ros.spin_until(lambda: (d := diag()) is not None and d.level != DiagnosticStatus.ERROR,
                   timeout=5.0, what="the ERROR to clear")


def test_bad_parameters_are_refused(ros: RosHarness) -> None:
    with pytest.raises(ParameterError, match="baud"):
        _driver(ros, "/dev/null", baud=12)
    with pytest.raises(ParameterError, match="watchdog"):
        _driver(ros, "/dev/null", watchdog=math.nan)
