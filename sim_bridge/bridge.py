"""The ROS side shared by every hardware stand-in: robots, lockstep or realtime ticks, clock.

A bridge serves, for each robot ``/<team>/<robot>``, the hardware flows of DESIGN.md ("Sim and
real"): ``motor_voltages`` in, sensors out. :class:`BridgeNode` owns the tick loop:

* **lockstep** (default): publish the sensors of tick k (all stamped ``t_k``), wait until every
  robot's voltages stamped ``t_k`` have arrived, then step by one control period. If a robot is
  silent for ``lockstep_timeout`` wall seconds the tick closes anyway and the watchdog of
  :class:`~sim_bridge.lockstep.Lockstep` holds its last voltages, or zeroes them once none came
  for ``watchdog`` seconds of sim time (reported on ``/diagnostics`` at once, key ``zeroed``,
  and again when the robot answers).
* **realtime**: step on a wall-clock timer with the newest commands.

Subclasses implement :meth:`advance` (physics for one period) and :meth:`publish_sensors`, and
:meth:`robot_truth` for ``/sim/ground_truth``; ``/clock`` is published here.
"""

from __future__ import annotations

import functools
import time
from abc import abstractmethod
from typing import Any

from builtin_interfaces.msg import Time as TimeMsg
from omni_msgs.msg import EndpointMatches, GroundTruth, GroundTruthRobot, MotorVoltages
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

from omni_runtime import cdr, intra, matching, qos
from omni_runtime.names import FIELD_FRAME, parse_robot_namespace
from omni_runtime.node import OmniNode, all_finite, sec_to_stamp
from omni_runtime.params import Param, ParameterError
from sim_bridge.lockstep import Lockstep, Voltages

__all__ = ["BRIDGE_PARAMS", "BridgeNode"]

BRIDGE_PARAMS = (
    Param("robots", ["/cyan/r1"], "robot namespaces /<team>/<robot>"),
    Param("poses", [0.0, 0.0, 0.0], "start poses x, y, theta per robot, field frame (m, rad)"),
    Param("rate", 100.0, "control rate: ticks per sim second, Hz", min=10.0, max=2000.0),
    Param("mode", "lockstep", "lockstep or realtime (DESIGN.md Time)",
          choices=("lockstep", "realtime")),
    Param("lockstep_timeout", 1.0, "wall seconds to wait for a tick's commands",
          min=0.001, max=60.0),
    Param("watchdog", 0.15, "sim seconds without commands before a robot is zeroed, s",
          min=0.01, max=10.0),
    Param("seed", 1, "noise seed", min=0, max=2**31 - 1),
    Param("duration", 0.0, "stop stepping after this sim time, s (0: run forever)",
          min=0.0, max=1e6),
    Param("start_settle", 1.0, "wall seconds the graph must stay unchanged, once every robot's "
          "command publisher and encoder subscriber are matched, before tick 0 (discovery of "
          "every link finished, so the first ticks are answered and runs repeat)",
          min=0.0, max=60.0),
    Param("start_timeout", 30.0, "wall seconds to wait for the robots before starting anyway",
          min=0.0, max=600.0),
)


_WATCH_PERIOD = 0.25
"""Wall seconds between two looks for a lockstep tick silent for ``lockstep_timeout`` (at most
a quarter of it): the timer woke the simulator 50 times a second all match long before, on the
lockstep's critical path."""
_START_CHECK = 0.1
"""Wall seconds between two looks at the graph before the start (each walks every topic's
endpoints and every process's report: 8-20 ms in a 4v4 match's simulator, cProfile)."""


class BridgeNode(OmniNode):
    """Tick loop, commands and clock of a hardware stand-in (see module docstring)."""

    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        self.namespaces: list[str] = list(p["robots"])
        try:
            self.robot_ids = [parse_robot_namespace(ns) for ns in self.namespaces]
        except ValueError as err:
            raise ParameterError(f"{self.get_fully_qualified_name()}: parameter 'robots': "
                                 f"{err}") from None
        poses = list(p["poses"])
        if len(poses) == 3:
            poses = poses * len(self.namespaces)
        if len(poses) != 3 * len(self.namespaces):
            raise ParameterError(
                f"{self.get_fully_qualified_name()}: parameter 'poses' has {len(p['poses'])} "
                f"values; allowed: 3 or 3 per robot ({3 * len(self.namespaces)})")
        self.start_poses = [(poses[3 * i], poses[3 * i + 1], poses[3 * i + 2])
                            for i in range(len(self.namespaces))]
        self.lockstep = Lockstep(self.namespaces, 1.0 / p["rate"], self.u_max(), p["watchdog"])
        self._realtime = p["mode"] == "realtime"
        self._tick_wall = time.monotonic()
        self._finished = False
        self._zeroed: set[str] = set()  # robots zeroed as last reported on /diagnostics
        self._started = False
        self._created = time.monotonic()
        self._check_due = 0.0  # time.monotonic() of the next look at the graph before the start
        self._connected_since: float | None = None
        self._last_graph: tuple[tuple[str, int, int], ...] = ()
        #: the newest report of each process on what its endpoints are matched with
        self._matches: dict[str, EndpointMatches] = {}
        self._matches_sub = self.create_subscription(
            EndpointMatches, matching.TOPIC, self._on_matches, qos.ANNOUNCEMENTS)
        #: publishers whose subscribers mark a robot as connected (its encoder topic)
        self.sensor_publishers: list[Any] = []
        self._clock_pub = self.create_publisher(ClockMsg, "/clock", qos.SENSOR)
        self._truth_pub = self.create_publisher(GroundTruth, "/sim/ground_truth", qos.STREAM)
        self._command_subs = [
            # raw: the stamp and the three voltages are read from the bytes (omni_runtime.cdr)
            self.create_subscription(MotorVoltages, f"{ns}/motor_voltages",
                                     functools.partial(self._on_voltages, ns), qos.COMMAND,
                                     raw=True, local_messages=True)
            for ns in self.namespaces]
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = 1.0 / p["rate"] if self._realtime else 0.02
        self._timer = self.create_timer(period, self._on_timer, clock=steady)

    # -- for subclasses ---------------------------------------------------------------------
    @abstractmethod
    def u_max(self) -> float:
        """Voltage limit of the motors, V."""

    @abstractmethod
    def advance(self, voltages: dict[str, Voltages], dt: float) -> None:
        """Step the physics by ``dt`` with these voltages per robot namespace."""

    @abstractmethod
    def publish_sensors(self, stamp: TimeMsg) -> None:
        """Publish every robot's sensor data of the current tick."""

    @abstractmethod
    def robot_truth(self, ns: str) -> tuple[float, float, float, float, float, float]:
        """True ``(x, y, theta, vx, vy, omega)`` of a robot, field frame."""

    def ball_truth(self) -> tuple[float, float, float, float, float, float] | None:
        """True ball ``(x, y, z, vx, vy, vz)``, or None when there is no ball."""
        return None

    def start(self) -> None:
        """Arm the loop; call at the end of the subclass's ``__init__``.

        Tick 0 goes out once every robot is connected (a publisher on each ``motor_voltages``
        and a subscriber on each sensor publisher), every process that reports its matches
        (:mod:`omni_runtime.matching`: those of the stack) has every endpoint matched with all
        the graph shows on its topic and nothing pending, and the domain's graph (every
        topic's publisher and subscriber counts) has not changed for ``start_settle`` wall
        seconds; or after ``start_timeout``, with a warning naming what was missing.
        """
        self._created = time.monotonic()
        self._check_start()

    def _graph(self) -> tuple[tuple[str, int, int], ...]:
        """Every topic of the domain with its publisher and subscriber counts."""
        return tuple(sorted((name, self.count_publishers(name), self.count_subscribers(name))
                            for name, _types in self.get_topic_names_and_types()))

    def _on_matches(self, msg: EndpointMatches) -> None:
        if not self._started:
            self._matches[msg.source] = msg

    def unmatched(self, graph: tuple[tuple[str, int, int], ...]) -> list[str]:
        """What the processes' reports say is not matched yet, against this node's view of the
        graph (``graph``: :meth:`_graph`'s; :func:`omni_runtime.matching.unmatched`)."""
        live = {f"{ns.rstrip('/')}/{n}" for n, ns in self.get_node_names_and_namespaces()}
        counts = {name: (pubs, subs) for name, pubs, subs in graph}

        def peers(topic: str, publisher: bool) -> int:
            pubs, subs = counts.get(topic, (0, 0))
            return subs if publisher else pubs

        reports = dict(self._matches)
        own = matching.for_context(self.context)
        if own is not None and own.nodes:  # its own process's, which DDS does not bring
            reports[own.source] = own.report()
        return matching.unmatched(list(reports.values()), peers, live.__contains__)

    def _check_start(self) -> None:
        now = time.monotonic()
        connected = all(s.get_publisher_count() > 0 for s in self._command_subs) and all(
            p.get_subscription_count() > 0 for p in self.sensor_publishers)
        graph = self._graph() if connected else ()
        missing = self.unmatched(graph) if connected else []
        if graph != self._last_graph:  # discovery still going on somewhere: wait for quiet
            self._last_graph = graph
            self._connected_since = None
        if not connected or missing:
            self._connected_since = None
            if now - self._created < self.params["start_timeout"]:
                return
            if not connected:
                self.get_logger().warning("not every robot is connected; starting anyway")
            else:
                more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
                self.get_logger().warning(f"starting anyway, not every endpoint matched: "
                                          f"{'; '.join(missing[:3])}{more}")
        elif self._connected_since is None:
            self._connected_since = now
        since = self._connected_since
        if since is not None and now - since < self.params["start_settle"]:
            return
        self._started = True
        if not self._realtime:  # from now on the timer only watches for a silent tick
            self._timer.timer_period_ns = int(min(_WATCH_PERIOD,
                                                  self.params["lockstep_timeout"] / 4) * 1e9)
        self._publish_tick()

    # -- the loop ---------------------------------------------------------------------------
    def _on_voltages(self, ns: str, data: bytes | MotorVoltages) -> None:
        try:
            (sec, nanosec), voltages = cdr.motor_voltages(data)
        except cdr.CdrError as err:
            self.reject(f"{ns}: voltages that do not decode: {err}")
            return
        if not self._started:  # nothing to answer yet; still count garbage
            if not all_finite(voltages):
                self.reject(f"{ns}: non-finite voltages")
            return
        ok = self.lockstep.command(ns, sec + nanosec * 1e-9, list(voltages),
                                   any_tick=self._realtime)
        if not ok:
            self.reject(f"{ns}: voltages refused (another tick's stamp, or non-finite)")
            return
        if not self._realtime and self.lockstep.ready():
            self._step()

    def _on_timer(self) -> None:
        if not self._started:
            now = time.monotonic()
            if now >= self._check_due:  # a look at the whole graph costs some ms
                self._check_due = now + _START_CHECK
                self._check_start()
        elif self._realtime:
            self._step()
        elif time.monotonic() - self._tick_wall > self.params["lockstep_timeout"]:
            missing = ", ".join(self.lockstep.missing())
            self.get_logger().warning(f"tick {self.lockstep.tick}: no command from {missing}; "
                                      "going on", throttle_duration_sec=5.0)
            self._step()

    def _step(self) -> None:
        if self._finished:
            return
        voltages = self.lockstep.advance()
        zeroed = set(self.lockstep.zeroed())
        for ns in zeroed - self._zeroed:
            self.get_logger().warning(f"watchdog: no voltages from {ns} for "
                                      f"{self.params['watchdog']:.2f} s of sim time; motors "
                                      "zeroed")
        if zeroed != self._zeroed:  # reported at once, not at the next second
            self._zeroed = zeroed
            self.publish_diagnostics()
        self.advance(voltages, self.lockstep.dt)
        duration = self.params["duration"]
        if duration > 0.0 and self.lockstep.time >= duration - 1e-9:
            self._finished = True
        self._publish_tick()

    @property
    def finished(self) -> bool:
        """True once ``duration`` of sim time has been simulated."""
        return self._finished

    def _publish_tick(self) -> None:
        self._tick_wall = time.monotonic()
        stamp = sec_to_stamp(self.lockstep.time)
        # no one reads /clock in a match without a recorder: 61 us a tick on the lockstep's
        # critical path (rclpy's publish, instrumented) for nothing
        if intra.has_readers(self._clock_pub):
            self._clock_pub.publish(ClockMsg(clock=stamp))
        truth = GroundTruth(tick=self.lockstep.tick)
        truth.header.stamp = stamp
        truth.header.frame_id = FIELD_FRAME
        for ns, (team, robot) in zip(self.namespaces, self.robot_ids, strict=True):
            x, y, th, vx, vy, w = self.robot_truth(ns)
            truth.robots.append(GroundTruthRobot(team=team, robot=robot, x=x, y=y, theta=th,
                                                 vx=vx, vy=vy, omega=w))
        ball = self.ball_truth()
        if ball is not None:
            p, v = truth.ball_position, truth.ball_velocity
            p.x, p.y, p.z, v.x, v.y, v.z = ball
        self.publish_sensors(stamp)
        self._truth_pub.publish(truth)

    def diagnostic_values(self) -> dict[str, str]:
        return {"tick": str(self.lockstep.tick), "sim_time": f"{self.lockstep.time:.3f}",
                "zeroed": ",".join(self.lockstep.zeroed()),
                **{f"lockstep: {k}": str(v) for k, v in self.lockstep.rejected.items()}}
