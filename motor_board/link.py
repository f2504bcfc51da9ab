"""The host side of the motor-board link: port, handshake, commands, watchdog (pure, no ROS).

:class:`BoardLink` owns one serial port (pyserial, with read and write timeouts). It opens the
port, says :class:`~motor_board.protocol.Hello` until the board answers with a matching
protocol version, then passes the board's status frames up and sends voltages and kicker
commands down. Every frame is CRC-checked by the :class:`~motor_board.protocol.Deframer`;
rejects are counted by reason. When the port disappears (the cable is pulled) the link closes,
forgets the last command (a reconnected board starts at zero) and tries again every
``reconnect_period``.

Safety, in one place: a voltage that is not finite is never sent (zeros go instead, counted);
finite ones are clipped to ``+-u_max``; :meth:`BoardLink.watchdog` sends zeros once no command
has come for ``watchdog`` seconds (150 ms) and keeps sending them, so the board's own watchdog
(500 ms) only trips when the host is gone.

Times are passed in (``now``, seconds of a monotonic clock). :meth:`read` blocks up to the read
timeout and is meant for one reader thread; the other methods may be called from another
thread (a lock guards the port and the state).
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import serial

from motor_board import protocol as p

__all__ = ["BoardLink", "LinkConfig"]


@dataclass(frozen=True)
class LinkConfig:
    """Port and timing of a link (SI units)."""

    port: str = "/dev/ttyACM0"
    baud: int = 1_000_000
    read_timeout: float = 0.02
    write_timeout: float = 0.05
    reconnect_period: float = 0.5
    hello_period: float = 0.2
    watchdog: float = 0.15
    keepalive: float = 0.05
    """While the host watchdog holds zeros, they are resent this often, s."""
    silence: float = 0.5
    """A running board that sends no status for this long is greeted again, s."""
    u_max: float = 24.0


def _open_serial(cfg: LinkConfig) -> Any:
    return serial.Serial(cfg.port, cfg.baud, timeout=cfg.read_timeout,
                         write_timeout=cfg.write_timeout, exclusive=True)


class BoardLink:
    """One board behind one serial port (see module docstring)."""

    def __init__(self, config: LinkConfig,
                 open_port: Callable[[LinkConfig], Any] = _open_serial) -> None:
        self.config = config
        self._open_port = open_port
        self._lock = threading.Lock()
        self._port: Any = None
        self.deframer = p.Deframer()
        self.sequence = p.SequenceCheck()
        self.rejected: Counter[str] = Counter()
        self.state = "closed"  # closed | handshake | running | version mismatch
        self.board: p.HelloAck | None = None
        self.error = "not opened yet"
        self.last_drop = ""
        """Why the port was last closed (kept after a reconnect, for the diagnostics)."""
        self.connects = 0
        self.disconnects = 0
        self.sent = 0
        self._tx_seq = 0
        self._last_try = -math.inf
        self._last_hello = -math.inf
        self._last_command = -math.inf
        self._last_sent = -math.inf
        self._last_status = -math.inf
        self.zeroed = True  # True while the host watchdog holds zeros (no command yet)
        self.last_voltages = (0.0, 0.0, 0.0)

    # -- connection -------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._port is not None

    def connect(self, now: float) -> bool:
        """Open the port if closed and it is time to try; True when the port is open."""
        with self._lock:
            if self._port is not None:
                return True
            if now - self._last_try < self.config.reconnect_period:
                return False
            self._last_try = now
            try:
                port = self._open_port(self.config)
                port.reset_input_buffer()  # what the board said before we listened is stale
            except (serial.SerialException, OSError, ValueError) as err:
                self.error = f"cannot open {self.config.port}: {err}"
                return False
            self._port = port
            self.connects += 1
            self.deframer.reset()
            self.sequence.reset()
            self.state, self.board, self.error = "handshake", None, ""
            self._last_hello = -math.inf
            self.zeroed, self.last_voltages = True, (0.0, 0.0, 0.0)
            self._last_command = -math.inf
            self._hello(now)
            return True

    def _drop(self, port: Any, reason: str) -> None:
        """Close ``port`` after an I/O error (caller holds the lock)."""
        if self._port is not port or port is None:
            return
        with contextlib.suppress(serial.SerialException, OSError):
            port.close()
        self._port = None
        self.disconnects += 1
        self.state, self.error, self.last_drop = "closed", reason, reason
        self.zeroed, self.last_voltages = True, (0.0, 0.0, 0.0)  # nothing resumes by itself

    def close(self) -> None:
        with self._lock:
            if self._port is not None:
                self._drop(self._port, "closed by the host")

    def _write(self, msg: p.Message) -> bool:
        """Send one frame (caller holds the lock); False if the port failed."""
        port = self._port
        if port is None:
            return False
        frame = p.encode(msg, self._tx_seq)
        self._tx_seq = (self._tx_seq + 1) & 0xFFFF  # a frame cut by a timeout is lost, not reused
        try:
            port.write(frame)
        except serial.SerialTimeoutException:
            # Not a dead port: pyserial also raises it after a complete write when this thread
            # was descheduled past write_timeout (a loaded host), and a board that does not
            # read is found by the silence check. A partial frame costs only itself (the
            # board's deframer resynchronises at the next delimiter).
            self.rejected["write timeouts (port kept)"] += 1
            return False
        except (serial.SerialException, OSError) as err:
            self._drop(port, f"write failed: {err}")
            return False
        self.sent += 1
        return True

    def _hello(self, now: float) -> None:
        if now - self._last_hello >= self.config.hello_period:
            self._last_hello = now
            self._write(p.Hello(p.PROTOCOL_VERSION))

    # -- frames in --------------------------------------------------------------------------
    def read(self, now_fn: Callable[[], float]) -> list[p.Status]:
        """Bytes from the port (blocking up to the read timeout): the new status frames.

        Also completes the handshake. On an I/O error the port is closed (see :meth:`connect`).
        """
        port = self._port
        if port is None:
            return []
        try:
            data = port.read(max(1, port.in_waiting))
        except (serial.SerialException, OSError, TypeError) as err:
            with self._lock:
                self._drop(port, f"port lost: {err}")
            return []
        out: list[p.Status] = []
        with self._lock:
            if self._port is not port:
                return []
            now = now_fn()
            for seq, msg in self.deframer.feed(data):
                if isinstance(msg, p.HelloAck):
                    self.sequence.reset()
                    self.sequence.accept(seq)
                    self.board = msg
                    if msg.version != p.PROTOCOL_VERSION:
                        self.state = "version mismatch"
                        self.error = (f"board speaks protocol {msg.version}, this driver "
                                      f"{p.PROTOCOL_VERSION}")
                    else:
                        self.state, self.error = "running", ""
                        self._last_status = now
                    continue
                if not self.sequence.accept(seq):
                    self.rejected["stale sequence"] += 1
                    continue
                if not isinstance(msg, p.Status):
                    self.rejected[f"{type(msg).__name__} from the board"] += 1
                elif self.state != "running":
                    self.rejected["status before the handshake"] += 1
                else:
                    self._last_status = now
                    out.append(msg)
            if self.state == "handshake":
                self._hello(now)
        return out

    # -- frames out -------------------------------------------------------------------------
    def send_voltages(self, voltages: Sequence[float], now: float) -> bool:
        """Send a command (checked: no NaN ever goes out); True when it was written."""
        with self._lock:
            self._last_command = now
            self.zeroed = False
            u = self._checked(voltages)
            return self._send_voltages(u, 0, now)

    def _checked(self, voltages: Sequence[float]) -> tuple[float, float, float]:
        if len(voltages) != 3 or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in voltages):
            self.rejected["non-finite or malformed voltages (zeros sent)"] += 1
            return (0.0, 0.0, 0.0)
        lim = self.config.u_max
        if any(abs(v) > lim for v in voltages):
            self.rejected["voltages beyond u_max (clipped)"] += 1
        u1, u2, u3 = (max(-lim, min(lim, float(v))) for v in voltages)
        return (u1, u2, u3)

    def _send_voltages(self, u: tuple[float, float, float], flags: int, now: float) -> bool:
        if self.state != "running":
            return False
        self.last_voltages = u
        self._last_sent = now
        return self._write(p.Voltages(*u, flags=flags))

    def send_kicker(self, head: int, action: int, power: float) -> bool:
        """Send a kicker command (power in [0, 1]); refused (False, counted) when malformed."""
        if not (isinstance(power, (int, float)) and math.isfinite(power)
                and 0.0 <= power <= 1.0 and 0 <= head <= 2 and action in p.KickAction.ALL):
            with self._lock:
                self.rejected["malformed kicker command"] += 1
            return False
        with self._lock:
            if self.state != "running":
                return False
            return self._write(p.KickerCommand(head, action, round(power * 1000.0)))

    def watchdog(self, now: float) -> None:
        """Host watchdog: zeros once no command came for ``watchdog`` s, resent each keepalive.

        Call it often (every 10 ms or so); it also says hello while the handshake is open.
        """
        with self._lock:
            if self.state == "handshake":
                self._hello(now)
                return
            if self.state != "running":
                return
            if now - self._last_status >= self.config.silence:
                self.state, self.error = "handshake", "board silent: greeting it again"
                self.zeroed, self.last_voltages = True, (0.0, 0.0, 0.0)
                self._hello(now)
                return
            if not self.zeroed and now - self._last_command >= self.config.watchdog:
                self.zeroed = True
                self._send_voltages((0.0, 0.0, 0.0), p.Voltages.WATCHDOG_ZERO, now)
            elif self.zeroed and now - self._last_sent >= self.config.keepalive:
                self._send_voltages((0.0, 0.0, 0.0), p.Voltages.WATCHDOG_ZERO, now)

    def counters(self) -> dict[str, int]:
        """Every reject counter of the link (frames by reason, sequence, commands)."""
        out = {f"frame {k}": v for k, v in self.deframer.rejected.items()}
        out.update(self.rejected)
        out["frames lost (sequence gaps)"] = self.sequence.lost
        return {k: v for k, v in out.items() if v}
