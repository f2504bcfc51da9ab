"""``omni-board-emulator``: a motor board on a pseudo-terminal, for testing the driver without one.

:class:`BoardEmulator` is the board's firmware as a pure state machine on a time passed in (no
clock, no I/O): it takes the frames of ``motor_board/PROTOCOL.md``, moves a simulated robot with
the chapter's dynamics model (:class:`~omni_kinematics.dynamics.OmniDynamics`, eq. 12-17) under
the applied voltages, turns the passive wheels (eq. 39's wheel matrix,
:func:`~omni_kinematics.odometry.passive_wheel_matrix`) into encoder counts, charges the three
kicker capacitors, drains the battery, raises fault flags, and **cuts the motors** once no valid
frame has come for ``watchdog`` (500 ms), as a real board must. Its ground truth
(:attr:`BoardEmulator.truth`) and what it received (:attr:`BoardEmulator.received`, board time)
are there for tests.

:class:`PtyBoard` serves an emulator on a pseudo-terminal (``os.openpty``) in real time: it
prints the slave path (and makes the symlink ``--link`` to it), answers frames, sends a status
frame every ``1 / rate`` seconds, and can be unplugged and plugged in again (the port goes away
and comes back, as a USB board does).

    omni-board-emulator --link /tmp/omni-board [--rate 100] [--pose X Y THETA]
                        [--params-file robot.yaml] [--truth-log truth.jsonl] [--max-pause 0.1]

On a loaded machine the emulator's process can be paused for longer than a real board's control
period; with ``--max-pause`` (default 0.1 s) such a pause pauses the board's clock as well
(:meth:`PtyBoard.now`), so the model never runs for long on a command the host had no chance to
replace.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
import tty
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import yaml

from motor_board import protocol as p
from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams
from omni_kinematics.odometry import passive_wheel_matrix

__all__ = ["BoardConfig", "BoardEmulator", "PtyBoard", "main", "spawn", "stop"]

_SUBSTEP = 1e-3  # s: encoder integration step (the model's own RK4 bound)
_TAU = 2.0 * math.pi


@dataclass(frozen=True)
class BoardConfig:
    """What the emulated board is (SI units)."""

    encoder_counts: int = 4096
    """Passive-wheel encoder counts per revolution."""
    status_rate: int = 100
    """Status frames per second, Hz."""
    watchdog: float = 0.5
    """Motors are cut after this long without a valid frame, s."""
    cap_full: float = 400.0
    """Kicker capacitor voltage when charged, V."""
    cap_charge_time: float = 2.0
    """Charger time from empty to full (constant current), s."""
    cap_min_fire: float = 40.0
    """Below this a coil fires no kick, V."""
    battery_full: float = 25.2
    """Battery voltage at rest, full (6S LiPo), V."""
    battery_empty: float = 19.8
    """Battery voltage at rest, empty (3.3 V a cell), V."""
    battery_capacity: float = 5.0 * 3600.0
    """Battery charge, A s (5 Ah)."""
    battery_resistance: float = 0.05
    """Internal resistance, Ohm."""
    battery_low: float = 21.0
    """BATTERY_LOW fault below this, V."""
    motor_resistance: float = 1.0
    """Motor winding resistance for the current drawn, Ohm."""


class BoardEmulator:
    """The firmware of a motor board on a given time ``now`` (s, the board clock; see module)."""

    def __init__(self, robot: RobotParams | None = None,
                 pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 config: BoardConfig | None = None, now: float = 0.0) -> None:
        self.robot = robot or RobotParams()
        self.config = config or BoardConfig()
        self.model = OmniDynamics(self.robot, *pose)
        self.angles = np.zeros(3)
        self.t0 = now
        self.time = now
        self.applied = (0.0, 0.0, 0.0)
        self.commanded = (0.0, 0.0, 0.0)
        self.session = False
        self.cut = True  # no command yet: motors off
        self.last_valid: float | None = None
        self.cut_at: float | None = None
        self.caps = [0.0, 0.0, 0.0]
        self.charging = [True, True, True]
        self.handlers = [False, False, False]
        self.ball_head: int | None = None
        self.kicks = 0
        self.fired: list[tuple[float, int, float]] = []
        self.battery_used = 0.0  # A s
        self.current = 0.0
        self.injected_faults = 0
        self.ack_seq = 0
        self.sequence = p.SequenceCheck()
        self.rejected: Counter[str] = Counter()
        #: valid voltages frames taken: (board time s, (u1, u2, u3), flags)
        self.received: deque[tuple[float, tuple[float, float, float], int]] = deque(
            maxlen=200_000)

    # -- frames in --------------------------------------------------------------------------
    def receive(self, seq: int, msg: p.Message, now: float) -> list[p.Message]:
        """Take one checked frame; return the replies."""
        self.advance(now)
        if isinstance(msg, p.Hello):
            if msg.version != p.PROTOCOL_VERSION:
                self.rejected["protocol version"] += 1
            self.session = True
            self.sequence.reset()
            self.sequence.accept(seq)
            self.last_valid = now
            # a new session starts at rest: a host that greets again (it lost the board's
            # status) holds zeros, and the motors must not keep its last command meanwhile
            self.commanded = (0.0, 0.0, 0.0)
            self._apply()
            return [p.HelloAck(p.PROTOCOL_VERSION, self.config.encoder_counts,
                               self.config.status_rate, self.robot.u_max)]
        if not self.session:
            self.rejected["no session (hello first)"] += 1
            return []
        if not self.sequence.accept(seq):
            self.rejected["stale sequence"] += 1
            return []
        self.last_valid = now
        if isinstance(msg, p.Voltages):
            self.ack_seq = seq
            self.commanded = msg.voltages
            self.received.append((now - self.t0, msg.voltages, msg.flags))
            if self.cut:
                self.cut, self.cut_at = False, None
            self._apply()
        elif isinstance(msg, p.KickerCommand):
            self._kicker(msg, now)
        else:
            self.rejected[f"{type(msg).__name__} from the host"] += 1
        return []

    def _apply(self) -> None:
        """Applied voltages: the command clipped to u_max and to what the battery gives."""
        lim = min(self.robot.u_max, self.battery_voltage())
        self.applied = (0.0, 0.0, 0.0) if self.cut else tuple(  # type: ignore[assignment]
            max(-lim, min(lim, u)) for u in self.commanded)

    def _kicker(self, msg: p.KickerCommand, now: float) -> None:
        h = msg.head
        if msg.action == p.KickAction.FIRE:
            if self.caps[h] >= self.config.cap_min_fire:
                power = msg.power / 1000.0
                self.kicks += 1
                self.fired.append((now - self.t0, h, power))
                self.caps[h] *= 1.0 - power  # the pulse length drains the capacitor
                if self.ball_head == h:
                    self.ball_head = None
        elif msg.action in (p.KickAction.HANDLER_ON, p.KickAction.HANDLER_OFF):
            self.handlers[h] = msg.action == p.KickAction.HANDLER_ON
        else:
            self.charging[h] = msg.action == p.KickAction.CHARGE_ON

    # -- time -------------------------------------------------------------------------------
    def advance(self, now: float) -> None:
        """Run the board up to ``now``: watchdog, robot, encoders, capacitors, battery."""
        dt = now - self.time
        if not math.isfinite(dt) or dt <= 0.0:
            return
        w = self.config.watchdog
        if not self.cut and self.last_valid is not None and now - self.last_valid >= w:
            cut_at = self.last_valid + w  # the motors stop at the watchdog's time, not later
            self._move(cut_at - self.time)
            self.time = cut_at
            self.cut, self.cut_at = True, cut_at - self.t0
            self._apply()
            dt = now - self.time
        self._move(dt)
        self.time = now

    def _move(self, dt: float) -> None:
        if dt <= 0.0:
            return
        n = max(1, math.ceil(dt / _SUBSTEP - 1e-9))
        h = dt / n
        rates = self.wheel_rates()
        for _ in range(n):
            self.model.step(self.applied, h)
            new = self.wheel_rates()
            self.angles += 0.5 * (rates + new) * h
            rates = new
        c = self.config
        self.current = sum(abs(u - v) for u, v in zip(
            self.applied, self.model.wheel_ground_speeds() * self.robot.beta / self.robot.alpha,
            strict=True)) / c.motor_resistance
        step = c.cap_full / c.cap_charge_time * dt
        for i in range(3):
            if self.charging[i] and self.caps[i] < c.cap_full:
                self.caps[i] = min(c.cap_full, self.caps[i] + step)
                self.current += 2.0  # charger draw, A
        self.battery_used += self.current * dt

    def wheel_rates(self) -> np.ndarray:
        """Passive-wheel rates from the robot's twist (eq. 39's matrix), rad/s."""
        r, m = self.robot, self.model
        return passive_wheel_matrix(m.theta, r.odo_L, r.odo_r, r.odo_offset) @ np.array(
            [m.vx, m.vy, m.omega])

    def battery_voltage(self) -> float:
        c = self.config
        soc = max(0.0, 1.0 - self.battery_used / c.battery_capacity)
        rest = c.battery_empty + (c.battery_full - c.battery_empty) * soc
        return max(0.0, rest - c.battery_resistance * self.current)

    # -- frames out -------------------------------------------------------------------------
    def faults(self) -> int:
        bits = self.injected_faults
        if self.cut and self.last_valid is not None:
            bits |= p.Fault.WATCHDOG
        if self.battery_voltage() < self.config.battery_low:
            bits |= p.Fault.BATTERY_LOW
        return bits

    def status(self) -> p.Status:
        """The status frame of the current time."""
        counts = self.config.encoder_counts

        def enc(a: float) -> int:
            c = math.floor(a / _TAU * counts)
            return (c + 2**31) % 2**32 - 2**31  # int32, wrapping like a hardware counter

        ball = 0 if self.ball_head is None else 1 << self.ball_head
        caps = [min(65535, round(v * 10.0)) for v in self.caps]
        applied = [round(u * 100.0) for u in self.applied]
        return p.Status(
            board_time_us=round((self.time - self.t0) * 1e6), enc1=enc(self.angles[0]),
            enc2=enc(self.angles[1]), enc3=enc(self.angles[2]), cap1=caps[0], cap2=caps[1],
            cap3=caps[2], ball=ball,
            handlers=sum(1 << i for i in range(3) if self.handlers[i]),
            battery_mv=round(self.battery_voltage() * 1000.0), faults=self.faults(),
            watchdog=int(self.cut), kicks=self.kicks, ack_seq=self.ack_seq,
            applied1=applied[0], applied2=applied[1], applied3=applied[2])

    @property
    def truth(self) -> tuple[float, float, float, float, float, float]:
        """True ``(x, y, theta, vx, vy, omega)`` of the simulated robot, field frame."""
        m = self.model
        return (m.x, m.y, m.theta, m.vx, m.vy, m.omega)


class PtyBoard:
    """A :class:`BoardEmulator` on a pseudo-terminal, in real time (see module docstring).

    ``corrupt`` (tests) may change the bytes the board sends. Run :meth:`serve` in a thread or
    as the main loop; :meth:`stop` ends it. All access to :attr:`board` from another thread
    goes through :attr:`lock`.
    """

    def __init__(self, board: BoardEmulator, link: Path | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 max_pause: float | None = None) -> None:
        self.board = board
        self.link = link
        self.clock = clock
        self._offset = board.time - clock()  # the board's clock goes on from where it stands
        self._last_now: float | None = None
        self.max_pause = max_pause
        """Longest step of the board's clock between two looks at it, s, or None (see
        :meth:`now`)."""
        self.paused = 0.0
        """Time this process was paused beyond ``max_pause`` and the board's clock with it, s."""
        self.lock = threading.Lock()
        self.deframer = p.Deframer()
        self.master: int | None = None
        self._slave: int | None = None
        self.path = ""
        self.tx_seq = 0
        self.tx_dropped = 0
        self._stop = threading.Event()
        self._plugged = threading.Event()
        self.plug()

    def now(self) -> float:
        """The board's time: ``clock`` shifted to where the board's clock stood at the start.

        With ``max_pause``, a pause of this process longer than that (a loaded machine) pauses
        the board's clock too: a real board does not pause, so the time it could not compute is not
        emulated as the last command held open-loop (it is counted in :attr:`paused`).
        """
        t = self.clock() + self._offset
        if (self.max_pause is not None and self._last_now is not None
                and t - self._last_now > self.max_pause):
            skipped = t - self._last_now - self.max_pause
            self._offset -= skipped
            self.paused += skipped
            t -= skipped
        self._last_now = t
        return t

    # -- the port ---------------------------------------------------------------------------
    def plug(self) -> str:
        """Open a new pseudo-terminal (the board is plugged in); return its slave path."""
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline before the driver opens it
        os.set_blocking(master, False)
        self.master, self._slave = master, slave
        self.path = os.ttyname(slave)
        self.deframer.reset()
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + ".new")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            tmp.symlink_to(self.path)
            tmp.replace(self.link)  # atomic: a reader never sees a missing link mid-replug
        self._plugged.set()
        return self.path

    def unplug(self) -> None:
        """Close the pseudo-terminal (the cable is pulled): the driver's port goes away."""
        self._plugged.clear()
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
        for fd in (self.master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.master = self._slave = None
        with self.lock:  # a real board loses power with its USB link: a new session follows
            self.board.session = False

    def _send(self, msg: p.Message, corrupt: Callable[[bytes], bytes] | None) -> None:
        frame = p.encode(msg, self.tx_seq)
        self.tx_seq = (self.tx_seq + 1) & 0xFFFF
        if corrupt is not None:
            frame = corrupt(frame)
        if self.master is None:
            return
        try:
            os.write(self.master, frame)
        except BlockingIOError:  # nobody reads the port: a board drops what it cannot send
            self.tx_dropped += 1
        except OSError as err:
            if err.errno not in (errno.EIO, errno.EBADF):
                raise
            self.tx_dropped += 1

    # -- the loop ---------------------------------------------------------------------------
    def serve(self, corrupt: Callable[[bytes], bytes] | None = None,
              on_status: Callable[[BoardEmulator], None] | None = None) -> None:
        """Answer frames and send status frames until :meth:`stop`."""
        period = 1.0 / self.board.config.status_rate
        next_status = self.now()
        while not self._stop.is_set():
            if self.master is None:
                self._plugged.wait(0.05)
                with self.lock:
                    self.board.advance(self.now())
                next_status = self.now()
                continue
            master = self.master
            wait = max(0.0, next_status - self.now())
            try:
                ready, _, _ = select.select([master], [], [], wait)
                data = os.read(master, 4096) if ready else b""
            except (OSError, ValueError):  # unplugged meanwhile, or no reader yet (EIO)
                data = b""
                if self.master == master:
                    time.sleep(min(wait, 0.005))
            now = self.now()
            with self.lock:
                before = sum(self.deframer.rejected.values())
                for seq, msg in self.deframer.feed(data):
                    for reply in self.board.receive(seq, msg, now):
                        self._send(reply, corrupt)
                self.board.rejected["frame"] += sum(self.deframer.rejected.values()) - before
                self.board.advance(now)
                if now >= next_status:
                    next_status = max(next_status + period, now - period)
                    if self.board.session:
                        self._send(self.board.status(), corrupt)
                    if on_status is not None:
                        on_status(self.board)

    def stop(self) -> None:
        self._stop.set()
        self._plugged.set()

    def close(self) -> None:
        self.stop()
        self.unplug()


def spawn(link: Path, *args: str, env: dict[str, str] | None = None,
          timeout: float = 20.0) -> subprocess.Popen[str]:
    """``omni-board-emulator --link link *args`` as a child process, once its port is there
    (for tests and benches; stop it with :func:`stop`). RuntimeError if it makes no port."""
    proc = subprocess.Popen([sys.executable, "-m", "motor_board.emulator", "--link", str(link),
                             *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + timeout
    while not link.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError(f"omni-board-emulator made no port: {proc.communicate()[1]}")
        time.sleep(0.05)
    return proc


def stop(proc: subprocess.Popen[str], timeout: float = 10.0) -> int:
    """SIGTERM a :func:`spawn`-ed emulator and wait; its exit code (0: a clean stop)."""
    proc.terminate()
    try:
        proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
    return proc.returncode


def _robot_params(path: Path | None) -> RobotParams:
    """``robot.*`` from a ``ros__parameters`` file (nested or dotted keys), or the defaults."""
    if path is None:
        return RobotParams()
    doc = yaml.safe_load(path.read_text()) or {}
    values: dict[str, Any] = {}
    for section in doc.values():
        params = (section or {}).get("ros__parameters", {}) if isinstance(section, dict) else {}
        values.update(params.get("robot", {}) or {})
        values.update({k[6:]: v for k, v in params.items() if k.startswith("robot.")})
    return RobotParams.from_mapping({k: float(v) for k, v in values.items()})


def _truth_logger(out: TextIO, every: int) -> Callable[[BoardEmulator], None]:
    count = 0

    def log(board: BoardEmulator) -> None:
        nonlocal count
        count += 1
        if count % every:
            return
        x, y, th, vx, vy, w = board.truth
        out.write(json.dumps({"t": round(board.time - board.t0, 6), "x": x, "y": y,
                              "theta": th, "vx": vx, "vy": vy, "omega": w,
                              "applied": list(board.applied), "cut": board.cut}) + "\n")
        out.flush()

    return log


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="omni-board-emulator",
                                     description="a motor board on a pseudo-terminal")
    parser.add_argument("--link", type=Path, help="make this symlink to the port's path")
    parser.add_argument("--rate", type=int, default=100, help="status frames per second")
    parser.add_argument("--counts", type=int, default=4096, help="encoder counts per turn")
    parser.add_argument("--watchdog", type=float, default=0.5,
                        help="cut the motors after this long without a valid frame, s")
    parser.add_argument("--pose", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                        metavar=("X", "Y", "THETA"), help="start pose, field frame (m, rad)")
    parser.add_argument("--params-file", type=Path,
                        help="ros__parameters YAML whose robot.* the simulated robot uses")
    parser.add_argument("--truth-log", type=Path,
                        help="append the true pose as JSON lines (t, x, y, theta, ...) here")
    parser.add_argument("--truth-every", type=int, default=1,
                        help="log every n-th status period")
    parser.add_argument("--max-pause", type=float, default=0.1,
                        help="a pause of this process longer than this pauses the board's clock "
                        "(no open-loop physics on a loaded machine), s; 0: off")
    args = parser.parse_args(argv)
    try:
        if not (1 <= args.rate <= 2000 and 1 <= args.counts <= 2**24
                and 0.01 <= args.watchdog <= 10.0 and args.truth_every >= 1
                and 0.0 <= args.max_pause <= 10.0):
            raise ValueError("--rate in [1, 2000], --counts in [1, 2^24], --watchdog in "
                             "[0.01, 10] s, --truth-every >= 1 and --max-pause in [0, 10] s "
                             "are allowed")
        if not all(math.isfinite(v) for v in args.pose):
            raise ValueError(f"--pose {args.pose} must be finite")
        config = replace(BoardConfig(), status_rate=args.rate, encoder_counts=args.counts,
                         watchdog=args.watchdog)
        board = BoardEmulator(_robot_params(args.params_file), tuple(args.pose), config,
                              now=time.monotonic())
    except (ValueError, OSError, yaml.YAMLError) as err:
        print(f"omni-board-emulator: {err}", file=sys.stderr)
        return 2
    server = PtyBoard(board, args.link, max_pause=args.max_pause or None)
    print(f"omni-board-emulator: port {server.path}"
          + (f" (link {args.link})" if args.link else ""), flush=True)
    signal.signal(signal.SIGTERM, lambda *_a: server.stop())
    log = open(args.truth_log, "a") if args.truth_log else None  # noqa: SIM115
    try:
        server.serve(on_status=_truth_logger(log, args.truth_every) if log else None)
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
        if log is not None:
            log.close()
        print(f"omni-board-emulator: stopped; its clock paused with the process for "
              f"{server.paused:.3f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
