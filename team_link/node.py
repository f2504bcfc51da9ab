"""Team-link node: the only process of a host that speaks on the radio (issue 9, items 3-4).

One per host. On a robot (namespace ``/<team>/<robot>``) it takes the robot's outgoing radio
topics from its localhost (``local_world``, ``role_status``), seals each in an
``omni_msgs/SignedEnvelope`` (:mod:`team_link.core`) and sends it on the radio's
``/<team>/team_link/uplink``; envelopes from ``/<team>/team_link/downlink`` that verify (role
assignment, game state, team world model, referee state) go onto the robot's localhost topics
of the same names. The ground station's link (namespace ``/<team>``) is the mirror image, for
the robots of ``robots``. Topic list: :func:`team_link.core.routes`.

Two DDS worlds, two processes: the node itself lives in the local domain (the process's
``ROS_DOMAIN_ID``), which must reach only localhost: every process of the host, this one included,
runs with the loopback-only Fast DDS profile (:func:`team_link.core.localhost_profile`,
``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``); ``LOCALHOST`` alone is accepted with a warning,
as Fast DDS then still listens on every interface. The radio half (:mod:`team_link.radio`), a
child process on ``radio_domain`` (which must differ) without that profile, only relays
envelopes over a pipe; it holds no key. So the motor-moving processes of the host are reachable
from the network only through what this node verified.

Dropped and counted on ``/diagnostics`` (``rejected: <reason>``): envelopes that are untagged,
with a truncated tag, a wrong key, forged, replayed, too old (:mod:`team_link.core`), for a topic
or from a sender this side does not take, with a payload that is not the named type; plain
(untagged) messages published on the radio under the names of this side's incoming topics.

Repeat routes (latched state) are re-sent every ``repeat_period`` with a new sequence, so a lost
envelope or a link cut is made good; a receiver publishes a repeat only if it carries news.
A robot that hears no team world model for ``own_view_after`` s publishes on its localhost its
own view instead: the world model of :mod:`world_model.fusion` over its own local world alone,
so its Role Engine plays on under its last role until the radio returns.

``impair.loss`` and ``impair.delay`` impair this link's sending (test and bench only: the
kernel of the CI machines has no netem).
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import os
import subprocess
import sys
import threading
import time
from array import array
from typing import Any

from omni_msgs.msg import LocalWorld, SignedEnvelope
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message, serialize_message

from omni_runtime import qos
from omni_runtime.dds_profile import PROFILE_VARS, user_profile
from omni_runtime.names import ROBOTS, TEAMS, parse_robot_namespace
from omni_runtime.node import OmniNode
from omni_runtime.params import Param, ParameterError
from team_link.core import (
    Envelope,
    Impairment,
    KeyFileError,
    Route,
    Signer,
    Verifier,
    default_key_path,
    load_key,
    localhost_profile,
    routes,
)
from team_link.radio import ENVELOPE, PLAIN, message_type, read_frame, write_frame
from world_model.fusion import ReportError, WorldModelConstructor, WorldModelParams
from world_model.node import model_to_msg, report_from_msg

__all__ = ["TeamLinkNode", "envelope_from_msg", "envelope_msg"]

_PRESETS = {"STATE": qos.STATE, "LATCHED": qos.LATCHED, "STREAM": qos.STREAM}


def envelope_msg(env: Envelope) -> SignedEnvelope:
    return SignedEnvelope(topic=env.topic, type_name=env.type_name, sender=env.sender,
                          key_id=env.key_id, sequence=env.sequence,
                          payload=array("B", env.payload), tag=array("B", env.tag))


def envelope_from_msg(msg: SignedEnvelope) -> Envelope:
    return Envelope(msg.topic, msg.type_name, msg.sender, int(msg.key_id), int(msg.sequence),
                    bytes(msg.payload), bytes(msg.tag))


class TeamLinkNode(OmniNode):
    """Signed radio link of one host (see the module docstring)."""

    PARAMS = (
        Param("robots", list(ROBOTS), "ground side: the team's robots", read_only=True),
        Param("key_file", "", "team key (omni-team-key generate); empty: "
              "$XDG_CONFIG_HOME/omni-soccer/keys/<team>.key", read_only=True),
        Param("radio_domain", 0, "ROS domain id of the radio side (must differ from the "
              "process's local ROS_DOMAIN_ID)", min=0, max=232, read_only=True),
        Param("radio_discovery", "SUBNET", "ROS_AUTOMATIC_DISCOVERY_RANGE of the radio side",
              choices=("SUBNET", "LOCALHOST"), read_only=True),
        Param("window", 0.5, "replay window: an envelope this much older (by its sender's "
              "clock) than the newest of that sender is still accepted once, s", min=0.001,
              max=60.0, read_only=True),
        Param("first_contact_max_age", 60.0, "a sender heard first must carry a sequence no "
              "older than this by the wall clock, s (0: any)", min=0.0, max=86400.0,
              read_only=True),
        Param("repeat_period", 1.0, "latched state is re-sent this often, s", min=0.05,
              max=60.0),
        Param("own_view_after", 1.0, "robot side: with no team world model for this long, "
              "publish the robot's own view, s (0: never)", min=0.0, max=60.0),
        Param("impair.loss", 0.0, "TEST ONLY: share of outgoing envelopes dropped",
              min=0.0, max=1.0),
        Param("impair.delay", 0.0, "TEST ONLY: outgoing envelopes held this long, s",
              min=0.0, max=5.0),
        Param("impair.seed", 1, "TEST ONLY: seed of the loss draw", min=0, max=2**31 - 1),
    )

    def __init__(self, name: str = "team_link", **kw: Any) -> None:
        super().__init__(name, **kw)
        self._lock = threading.Lock()  # the counters: both threads count
        self._pipe_lock = threading.Lock()  # the radio half's stdin, and replacing it
        self._configure()
        p = self.params
        self.verifier = Verifier(self._key, p["window"], p["first_contact_max_age"])
        self.signer = Signer(self._key, self.sender)
        self.sent = 0
        self.lost = 0
        self.own_views = 0
        self._held: list[tuple[float, int, SignedEnvelope]] = []
        self._order = itertools.count()
        self._last_out: dict[str, bytes] = {}  # repeat routes: newest payload sent
        self._last_in: dict[str, tuple[int, Any]] = {}  # repeat routes: (sequence, message)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._model_heard = time.monotonic()
        self._own_view: WorldModelConstructor | None = None

        outgoing, incoming = routes(self.side, self.team, self.robots)
        self._incoming = {r.topic: r for r in incoming}
        self._types = {r.type_name: message_type(r.type_name) for r in (*outgoing, *incoming)}
        self._local_pubs = {r.topic: self.create_publisher(self._types[r.type_name], r.topic,
                                                           _PRESETS[r.qos]) for r in incoming}
        for r in outgoing:
            self.create_subscription(self._types[r.type_name], r.topic, self._outgoing(r),
                                     _PRESETS[r.qos], raw=True)
        self._repeat_timer = self.create_timer(p["repeat_period"], self._repeat,
                                               clock=self._steady)
        self._release_timer: Any = None
        self.on_parameters_changed(["impair.delay"])
        self._start_radio(incoming)

    def on_parameters_changed(self, names: list[str]) -> None:
        p = self.params
        if "repeat_period" in names:
            self.destroy_timer(self._repeat_timer)
            self._repeat_timer = self.create_timer(p["repeat_period"], self._repeat,
                                                   clock=self._steady)
        if any(n.startswith("impair.") for n in names):
            self.impairment = Impairment(p["impair.loss"], p["impair.delay"],
                                         p["impair.seed"])
            if self.impairment.delay > 0 and self._release_timer is None:
                self._release_timer = self.create_timer(0.002, self._release,
                                                        clock=self._steady)

    # -- configuration ----------------------------------------------------------------------
    def _fail(self, name: str, reason: str) -> ParameterError:
        return ParameterError(f"{self.get_fully_qualified_name()}: parameter '{name}': {reason}")

    def _configure(self) -> None:
        p = self.params
        parts = [s for s in self.get_namespace().split("/") if s]
        if len(parts) == 1 and parts[0] in TEAMS:
            self.side, self.team = "ground", parts[0]
            self.robots = list(p["robots"])
            bad = [r for r in self.robots if r not in ROBOTS]
            if not self.robots or bad or len(set(self.robots)) != len(self.robots):
                raise self._fail("robots", f"{self.robots!r}; allowed: distinct names of "
                                 f"{', '.join(ROBOTS)}")
            self.sender = f"{self.team}/ground"
        else:
            try:
                self.team, robot = parse_robot_namespace(self.get_namespace())
            except ValueError as err:
                raise ParameterError(f"{self.get_fully_qualified_name()}: {err}; a team link "
                                     "runs in /<team> (ground) or /<team>/<robot>") from None
            self.side, self.robots, self.sender = "robot", [robot], f"{self.team}/{robot}"
        local = self.context.get_domain_id()
        if p["radio_domain"] == local:
            raise self._fail("radio_domain", f"value {local} is the local domain; allowed: "
                             "another domain id, so local nodes never join the radio")
        discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
        # the process's own profile (omni_runtime.dds_profile) says nothing of discovery
        profile = user_profile(os.environ)
        if discovery == "LOCALHOST":
            self.get_logger().warning(
                "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: Fast DDS still listens on every "
                "interface, so a host that names this one as a static peer reaches its nodes; "
                f"on a robot use FASTRTPS_DEFAULT_PROFILES_FILE={localhost_profile()} with "
                "ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT (README, team links)")
        elif discovery != "SYSTEM_DEFAULT" or not profile:
            raise ParameterError(
                f"{self.get_fully_qualified_name()}: the local side must discover only "
                f"localhost (ROS_AUTOMATIC_DISCOVERY_RANGE is {discovery or 'unset'}): set "
                f"FASTRTPS_DEFAULT_PROFILES_FILE={localhost_profile()} and "
                "ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT, or at least "
                "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST")
        path = p["key_file"] or str(default_key_path(self.team))
        try:
            self._key = load_key(path)
        except KeyFileError as err:
            raise self._fail("key_file", str(err)) from None

    def _start_radio(self, incoming: list[Route]) -> None:
        """The radio half (:mod:`team_link.radio`): a child process on ``radio_domain``; a
        thread reads what it hears."""
        # the radio half must not inherit the host's Fast DDS profile
        env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARS}
        env.update(ROS_DOMAIN_ID=str(self.params["radio_domain"]),
                   ROS_AUTOMATIC_DISCOVERY_RANGE=self.params["radio_discovery"])
        self._radio_cmd = [sys.executable, "-m", "team_link.radio", "--team", self.team,
                           "--side", self.side, "--name",
                           self.sender.replace("/", "_") + "_radio",
                           "--plain", *(f"{r.topic}={r.type_name}" for r in incoming)]
        self._radio_env = env
        self._closing = False
        self._radio_restarts = 0
        self._spawn_radio()
        self._radio_thread = threading.Thread(target=self._hear, daemon=True,
                                              name="team_link_radio")
        self._radio_thread.start()

    def _spawn_radio(self) -> None:
        self._radio = subprocess.Popen(self._radio_cmd, env=self._radio_env,
                                       stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def _hear(self) -> None:
        """Radio thread: frames from the radio half; restarts it if it dies."""
        while not self._closing:
            proc = self._radio
            assert proc.stdout is not None
            try:
                frame = read_frame(proc.stdout)
            except ValueError as err:
                frame = None
                self.get_logger().error(f"radio half: {err}")
            if frame is None:
                if self._closing:
                    return
                code = proc.wait()
                self.get_logger().error(f"radio half exited with code {code}; restarting it")
                time.sleep(0.5)
                with self._pipe_lock:
                    self._spawn_radio()
                self._radio_restarts += 1
                continue
            kind, data = frame
            if kind == ENVELOPE:
                try:
                    msg = deserialize_message(data, SignedEnvelope)
                except Exception:
                    self.reject("not a SignedEnvelope")
                    continue
                self._on_envelope(msg)
            elif kind == PLAIN:
                route = self._incoming.get(data.decode(errors="replace"))
                if route is not None:
                    self.reject(f"untagged: plain {route.type_name} on the radio")

    def _publish_radio(self, msg: SignedEnvelope) -> None:
        with self._pipe_lock:
            stdin = self._radio.stdin
            assert stdin is not None
            # the radio half died: _hear restarts it; this envelope is lost
            with contextlib.suppress(BrokenPipeError, ValueError):
                write_frame(stdin, ENVELOPE, serialize_message(msg))

    def destroy_node(self) -> None:
        self._closing = True
        proc = self._radio
        if proc.stdin is not None:
            proc.stdin.close()  # EOF: the radio half shuts down
        try:
            proc.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        self._radio_thread.join(timeout=2.0)
        super().destroy_node()

    # -- counters (two threads count) -------------------------------------------------------
    def reject(self, reason: str) -> None:
        with self._lock:
            super().reject(reason)

    def publish_diagnostics(self) -> None:
        with self._lock:
            super().publish_diagnostics()

    def diagnostic_values(self) -> dict[str, str]:
        values = {"side": self.side, "key id": f"{self.verifier.key_id:016x}",
                  "radio half restarts": str(self._radio_restarts),
                  "radio domain": str(self.params["radio_domain"]),
                  "sent": str(self.sent), "accepted": str(self.verifier.counts["accepted"]),
                  "own view models": str(self.own_views)}
        values.update({f"accepted from {s}": str(n)
                       for s, n in sorted(self.verifier.accepted.items())})
        if self.impairment.active:
            values["impaired: lost"] = str(self.lost)
        return values

    # -- out: localhost -> radio ------------------------------------------------------------
    def _outgoing(self, route: Route) -> Any:
        def forward(payload: bytes) -> None:
            if route.repeat:
                self._last_out[route.topic] = payload
            self._send(route, payload)
            if route.type_name == "omni_msgs/msg/LocalWorld":
                self._maybe_own_view(payload)
        return forward

    def _send(self, route: Route, payload: bytes) -> None:
        msg = envelope_msg(self.signer.seal(route.topic, route.type_name, payload))
        self.sent += 1
        if not self.impairment.delivers():
            self.lost += 1
        elif self.impairment.delay > 0:
            due = time.monotonic() + self.impairment.delay
            heapq.heappush(self._held, (due, next(self._order), msg))
        else:
            self._publish_radio(msg)

    def _release(self) -> None:
        now = time.monotonic()
        while self._held and self._held[0][0] <= now:
            self._publish_radio(heapq.heappop(self._held)[2])

    def _repeat(self) -> None:
        outgoing, _ = routes(self.side, self.team, self.robots)
        for route in outgoing:
            payload = self._last_out.get(route.topic)
            if payload is not None:
                self._send(route, payload)

    # -- in: radio -> localhost -------------------------------------------------------------
    def _allowed_sender(self, topic: str) -> str:
        if self.side == "robot":
            return f"{self.team}/ground"
        return "/".join(topic.split("/")[1:3])  # /cyan/r1/local_world -> cyan/r1

    def _on_envelope(self, msg: SignedEnvelope) -> None:
        env = envelope_from_msg(msg)
        route = self._incoming.get(env.topic)
        if route is None or route.type_name != env.type_name:
            self.reject(f"unexpected topic {env.topic!r} of type {env.type_name!r}")
            return
        if env.sender != self._allowed_sender(env.topic):
            self.reject(f"unexpected sender {env.sender!r} for {env.topic}")
            return
        reason = self.verifier.verify(env)
        if reason is not None:
            self.reject(reason)
            return
        try:
            content = deserialize_message(env.payload, self._types[env.type_name])
        except Exception:
            self.reject(f"payload is not a {env.type_name}")
            return
        if route.repeat:  # compared as messages: CDR padding bytes are not initialised
            last = self._last_in.get(env.topic)
            if last is not None and (env.sequence < last[0] or content == last[1]):
                return  # an older envelope overtaken, or a repeat of what was published
            self._last_in[env.topic] = (env.sequence, content)
        if route.type_name == "omni_msgs/msg/TeamWorldModel":
            self._model_heard = time.monotonic()
        self._local_pubs[env.topic].publish(env.payload)

    # -- own view (robot side, radio silent) -----------------------------------------------
    def _maybe_own_view(self, payload: bytes) -> None:
        after = self.params["own_view_after"]
        if self.side != "robot" or after <= 0 or time.monotonic() - self._model_heard < after:
            self._own_view = None
            return
        world = deserialize_message(payload, LocalWorld)
        try:
            report = report_from_msg(world)
        except ReportError as err:
            self.reject(f"own view: {err}")
            return
        if self._own_view is None:
            self._own_view = WorldModelConstructor(self.team, self.robots, WorldModelParams())
        reason = self._own_view.check(report)
        if reason is not None:
            self.reject(f"own view: {reason}")
            return
        self._own_view.add(report)
        model = self._own_view.fuse(report.stamp)
        self._local_pubs[f"/{self.team}/team_world_model"].publish(
            model_to_msg(model, world.header.stamp))
        self.own_views += 1
