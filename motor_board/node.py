"""Motor-board driver node: one real robot's hardware flows over a serial link.

Serves, under the robot's namespace, the same per-robot flows as the sim bridge (DESIGN.md "Sim
and real"), so the robot's node stack runs on it unchanged:

* in: ``motor_voltages`` (``omni_msgs/MotorVoltages``) and ``kicker_command``
  (``omni_msgs/KickerCommand``);
* out: ``joint_states`` (``sensor_msgs/JointState``, the three passive wheels, cumulative
  angles in rad and rates in rad/s, one per board status frame), ``kicker_state``
  (``omni_msgs/KickerState``: capacitor charge, ball-handler sensor and handler per head, at
  ``kicker_rate``) and ``battery`` (``sensor_msgs/BatteryState``, at ``kicker_rate``).

The image comes from a camera driver (``omni_camera``), not from the board. There is no
``/clock``: a board runs in real time, and so does this node (the stack leaves ``use_sim_time``
off). Sensor stamps are the board's clock mapped onto the host clock (the smallest host-minus-
board offset seen, allowed to drift by 100 ppm), so their spacing is the board's, not the
jitter of the host's reads.

The link (:class:`~motor_board.link.BoardLink`) is read by a thread, which also runs the host
watchdog (so zeros go out even while the executor is stuck); commands go out from the
executor. Every frame is CRC-checked; rejects are counted by reason and reported on
``/diagnostics`` with the board's fault flags, battery and watchdog state: level ERROR while the
port is gone or the board speaks another protocol version (the driver keeps trying to reconnect
every ``reconnect_period``), WARN for rejects or faults. A host watchdog sends zeros once no
command has come for ``watchdog`` seconds (150 ms); a NaN or infinite voltage is never sent
(zeros instead, counted).

    omni-node motor_board --namespace /cyan/r1 --ros-args -p port:=/dev/ttyACM0
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from omni_msgs.msg import KickerCommand, KickerHead, KickerState, MotorVoltages
from sensor_msgs.msg import BatteryState, JointState

from motor_board import protocol as p
from motor_board.link import BoardLink, LinkConfig
from omni_kinematics.node import ROBOT_PARAMS
from omni_runtime import qos
from omni_runtime.names import base_frame_of
from omni_runtime.node import OmniNode, all_finite, sec_to_stamp
from omni_runtime.params import Param

__all__ = ["MotorBoardNode"]

_HEAD_ANGLES = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
_ACTIONS = {KickerCommand.KICK: p.KickAction.FIRE,
            KickerCommand.HANDLER_ON: p.KickAction.HANDLER_ON,
            KickerCommand.HANDLER_OFF: p.KickAction.HANDLER_OFF}
_DRIFT = 1e-4  # s/s: board-clock drift the stamp mapping follows (100 ppm)


class MotorBoardNode(OmniNode):
    """Serial motor board -> the per-robot hardware flows (see module docstring)."""

    PARAMS = (
        *ROBOT_PARAMS,
        Param("port", "/dev/ttyACM0", "serial port of the board (a path or a pyserial URL)"),
        Param("baud", 1_000_000, "baud rate", min=1200, max=12_000_000),
        Param("read_timeout", 0.02, "serial read timeout, s", min=0.001, max=1.0),
        Param("write_timeout", 0.05, "serial write timeout, s", min=0.001, max=1.0),
        Param("reconnect_period", 0.5, "time between attempts to reopen a lost port, s",
              min=0.05, max=30.0),
        Param("watchdog", 0.15, "zero the voltages after this long without a command, s",
              min=0.01, max=2.0),
        Param("silence", 0.5, "greet the board again after this long without a status, s",
              min=0.05, max=10.0),
        Param("wheels", ["odo1", "odo2", "odo3"], "JointState names of passive wheels 1..3"),
        Param("encoder_counts", 0, "encoder counts per revolution; 0: as the board says",
              min=0, max=2**24),
        Param("kicker_rate", 30.0, "kicker_state and battery messages per second, Hz",
              min=0.1, max=1000.0),
        Param("kicker.charged_voltage", 350.0, "capacitor voltage from which a head counts "
              "as charged, V", min=1.0, max=1000.0),
        Param("kicker.full_voltage", 400.0, "capacitor voltage of charge 1.0, V",
              min=1.0, max=1000.0),
        Param("battery.cells", 6, "battery cells in series", min=1, max=24),
        Param("frame_id", "", "frame of the sensor messages; empty: <team>/<robot>/base_link"),
    )

    def __init__(self, name: str = "motor_board", **kw: Any) -> None:
        super().__init__(name, **kw)
        prm = self.params
        self._frame = prm["frame_id"] or base_frame_of(self.get_namespace())
        self.link = BoardLink(LinkConfig(
            port=prm["port"], baud=prm["baud"], read_timeout=prm["read_timeout"],
            write_timeout=prm["write_timeout"], reconnect_period=prm["reconnect_period"],
            watchdog=prm["watchdog"], silence=prm["silence"], u_max=prm["robot.u_max"]))
        self._lock = threading.Lock()
        self._offset: float | None = None  # host time - board time, s
        self._last_board: float | None = None
        self._last_stamp = -math.inf
        self._origin: tuple[int, int, int] | None = None  # counts at the session's start
        self._unwrapped = [0, 0, 0]
        self._raw: tuple[int, int, int] | None = None
        self._session = 0
        self._last_kicker = -math.inf
        self.status: p.Status | None = None
        self.statuses = 0
        self._joints = self.create_publisher(JointState, "joint_states", qos.SENSOR)
        self._kicker = self.create_publisher(KickerState, "kicker_state", qos.STATE)
        self._battery = self.create_publisher(BatteryState, "battery", qos.STATE)
        self.create_subscription(MotorVoltages, "motor_voltages", self._on_voltages,
                                 qos.COMMAND)
        self.create_subscription(KickerCommand, "kicker_command", self._on_kicker, qos.COMMAND)
        self._running = True
        self._thread = threading.Thread(target=self._read_loop, name=f"{name}-serial",
                                        daemon=True)
        self._thread.start()

    # -- commands ---------------------------------------------------------------------------
    def _on_voltages(self, msg: MotorVoltages) -> None:
        u = list(msg.voltages)
        if not all_finite(u):
            self.reject("non-finite voltages (zeros sent)")
        self.link.send_voltages(u, time.monotonic())

    def _on_kicker(self, msg: KickerCommand) -> None:
        if msg.action == KickerCommand.NONE:
            return
        action = _ACTIONS.get(msg.action)
        if action is None or msg.head > 2 or not (
                all_finite([msg.power]) and 0.0 <= msg.power <= 1.0):
            # one reason for all (a reason per value would grow the counters without bound)
            self.reject("kicker command out of range; allowed: head 0-2, "
                        "KICK/HANDLER_ON/HANDLER_OFF, power in [0, 1]")
            return
        self.link.send_kicker(msg.head, action, float(msg.power))

    # -- the serial thread ------------------------------------------------------------------
    def _read_loop(self) -> None:
        while self._running:
            if not self.link.connect(time.monotonic()):
                time.sleep(0.02)
                continue
            session = self.link.connects
            for status in self.link.read(time.monotonic):
                self._on_status(status, session)
            # here, not on an executor timer: zeros go out even while the executor is stuck
            self.link.watchdog(time.monotonic())

    def _stamp(self, board_t: float) -> float:
        """Host-clock stamp of a board time (see module docstring)."""
        host = self.get_clock().now().nanoseconds * 1e-9
        offset = host - board_t
        if self._offset is None or self._last_board is None:
            self._offset = offset
        else:
            self._offset = min(self._offset + _DRIFT * max(0.0, board_t - self._last_board),
                               offset)
        self._last_board = board_t
        stamp = max(board_t + self._offset, self._last_stamp + 1e-6)
        self._last_stamp = stamp
        return stamp

    def _on_status(self, status: p.Status, session: int) -> None:
        board = self.link.board
        counts = self.params["encoder_counts"] or (board.encoder_counts if board else 0)
        if counts <= 0:
            return
        with self._lock:
            if session != self._session:  # a new session: the board's counters restart
                self._session = session
                self._offset = self._last_board = None
                self._raw, self._unwrapped = None, [0, 0, 0]
            board_t = status.board_time_us * 1e-6
            prev_t = self._last_board
            raw = status.encoders
            prev_angles = [c * 2.0 * math.pi / counts for c in self._unwrapped]
            if self._raw is not None:  # int32 counters wrap: add the signed 32-bit step
                for i in range(3):
                    step = (raw[i] - self._raw[i] + 2**31) % 2**32 - 2**31
                    self._unwrapped[i] += step
            else:
                self._unwrapped = list(raw)
                prev_angles = [c * 2.0 * math.pi / counts for c in raw]
            self._raw = raw
            stamp = self._stamp(board_t)
            self.status = status
            self.statuses += 1
        angles = [c * 2.0 * math.pi / counts for c in self._unwrapped]
        dt = board_t - prev_t if prev_t is not None else 0.0
        js = JointState(name=list(self.params["wheels"]), position=angles,
                        velocity=[(a - b) / dt if dt > 0.0 else 0.0
                                  for a, b in zip(angles, prev_angles, strict=True)])
        js.header.stamp = sec_to_stamp(stamp)
        js.header.frame_id = self._frame
        self._joints.publish(js)
        if stamp - self._last_kicker >= 1.0 / self.params["kicker_rate"] - 1e-6:
            self._last_kicker = stamp
            self._publish_kicker(status, stamp)

    def _publish_kicker(self, status: p.Status, stamp: float) -> None:
        charged = self.params["kicker.charged_voltage"]
        full = self.params["kicker.full_voltage"]
        msg = KickerState(kicks=status.kicks, last_request_id=0)
        msg.header.stamp = sec_to_stamp(stamp)
        msg.header.frame_id = self._frame
        heads, ball_head = [], KickerState.NO_HEAD
        for i, (angle, cap) in enumerate(zip(_HEAD_ANGLES, status.capacitors, strict=True)):
            ball, held = bool(status.ball >> i & 1), bool(status.handlers >> i & 1)
            if ball and held and ball_head == KickerState.NO_HEAD:
                ball_head = i
            heads.append(KickerHead(angle=angle, charged=cap >= charged,
                                    charge=float(min(1.0, cap / full)), ball_present=ball,
                                    handler_on=held))
        msg.heads, msg.ball_head = heads, ball_head
        self._kicker.publish(msg)
        volts = status.battery_mv / 1000.0
        bat = BatteryState(voltage=float(volts), present=True,
                           power_supply_technology=BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO,
                           power_supply_health=BatteryState.POWER_SUPPLY_HEALTH_GOOD
                           if not status.faults & p.Fault.BATTERY_LOW
                           else BatteryState.POWER_SUPPLY_HEALTH_DEAD,
                           power_supply_status=BatteryState.POWER_SUPPLY_STATUS_DISCHARGING)
        cells = self.params["battery.cells"]
        bat.cell_voltage = [float(volts / cells)] * cells
        bat.current = bat.charge = bat.capacity = bat.design_capacity = math.nan
        bat.percentage = math.nan
        bat.temperature = math.nan
        bat.header.stamp = msg.header.stamp
        bat.header.frame_id = self._frame
        self._battery.publish(bat)

    # -- diagnostics ------------------------------------------------------------------------
    def diagnostic_values(self) -> dict[str, str]:
        link, status = self.link, self.status
        out = {"port": link.config.port, "link": link.state, "connects": str(link.connects),
               "disconnects": str(link.disconnects), "frames in": str(link.deframer.frames),
               "frames out": str(link.sent), "host watchdog": "zeros" if link.zeroed
               else "commanding", "last voltages": ", ".join(
                   f"{u:.2f}" for u in link.last_voltages)}
        if link.error:
            out["error"] = link.error
        if link.last_drop:
            out["last disconnect"] = link.last_drop
        # the link's own counters (frames, clipping) beside the node's input rejections
        out.update({f"link rejected: {k}": str(v) for k, v in link.counters().items()})
        if status is not None:
            out.update({"board time": f"{status.board_time_us * 1e-6:.3f}",
                        "battery": f"{status.battery_mv / 1000.0:.2f} V",
                        "board watchdog": "motors cut" if status.watchdog else "ok",
                        "faults": ", ".join(p.Fault.names(status.faults)) or "none",
                        "capacitors": ", ".join(f"{v:.0f} V" for v in status.capacitors)})
        return out

    def publish_diagnostics(self) -> None:
        """The link's state as one status: ERROR while no board is there (see module)."""
        link, status = self.link, self.status
        rejects = sum(self.rejections.values()) + sum(link.counters().values())
        if link.state in ("closed", "version mismatch"):
            level, text = DiagnosticStatus.ERROR, link.error or link.state
        elif link.state == "handshake":
            level, text = DiagnosticStatus.WARN, link.error or "waiting for the board's hello"
        elif status is not None and status.faults:
            level, text = DiagnosticStatus.WARN, ", ".join(p.Fault.names(status.faults))
        else:
            level = DiagnosticStatus.WARN if rejects else DiagnosticStatus.OK
            text = f"{rejects} inputs rejected"
        values = {f"rejected: {k}": str(v) for k, v in sorted(self.rejections.items())}
        values.update(self.diagnostic_values())
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), hardware_id=link.config.port,
            message=text, values=[KeyValue(key=k, value=v) for k, v in values.items()])])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def destroy_node(self) -> None:
        self._running = False
        self._thread.join(timeout=2.0)
        self.link.close()
        super().destroy_node()
