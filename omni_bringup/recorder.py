"""The recorder: every topic (or a selection) into one MCAP file (DESIGN.md "Recording").

``RecorderNode`` ("recorder" in the registry) discovers the graph's topics every
``discovery_period`` seconds. A new topic to record whose every publisher is served by a process's
tap (:mod:`omni_runtime.tap`: what the processes of the stack publish, sent to the recorder in
batches) is taken from the taps: the recorder asks for it in its request, and writes the batches'
messages, each with the wall-clock time its publisher sent it as ``log_time``. While a
publisher's process has a tap that has not named it yet (the node is still being made), the topic
waits (``tap_wait``). Any other topic is subscribed to, raw (the CDR bytes as they travelled),
with a QoS every publisher matches: reliable if all of them offer reliable, transient local if
all of them are latched (so a latched value published before the recorder joined is recorded
too), a deep queue so a busy moment loses nothing. The file is written by
:class:`omni_bringup.mcap_io.McapWriter` in the ros2 profile; its docstring says what the file
holds. Times on a subscribed topic: ``log_time`` is the DDS reception time of the message
(rmw's received timestamp, system clock, taken when the sample reached the recorder's reader,
not when the recorder got to it, so the order of topics in a lockstep run is kept);
``publish_time`` is the message's ``header.stamp`` when its type starts with a Header (a Clock:
its time), else the log time.

Messages are taken in rounds every ``batch_period`` (200 ms): a wake-up per message would cost a
wait set of every recorded topic per message (a 4v4 game: 134 topics, about 6700 messages per sim
second), and each round costs that wait set and an empty take per topic that had messages (in
one process, rounds of 65 messages cost ~2.4 us per message more than rounds of 260: 50 ms
against 200 ms of a match); the log times are the DDS reception times, so they do not change,
and a topic's queue (``queue_depth``) holds 5000 Hz of it between two rounds.

The recorder's own process has no tap (a tap of it would feed itself), so its publishers keep
their topics from the taps: ``/parameter_events`` (rare) and ``/rosout`` (rcl's, never a tap's)
are subscribed to. The busy one, ``/diagnostics``, comes from the taps all the same: the
recorder writes its own status into the file itself (:data:`SELF_WRITTEN`). As it closes the
file it adds what the recording cost (:meth:`RecorderNode.cost`).

A tapped topic that gets a publisher no tap serves goes over to a subscription: the batches'
messages of it published before that moment are still written, none after, so nothing is
recorded twice (what that publisher sent before the subscription matched is lost, as for any
topic discovered late).

**Pause.** The services ``~/pause`` and ``~/resume`` (``std_srvs/Trigger``, as ``ros2 bag
record``'s) stop and restart the writing; ``start_paused`` starts it stopped. While paused the
taps are asked for nothing (they keep and send nothing, so a paused recorder costs the match
next to nothing), and a message whose log time falls in a pause is not written, whichever way
it came: a batch sent after the pause holds messages kept before it, which are. The file says
when it was paused (``mcap_io.PAUSES_METADATA_NAME``).

SIGINT/SIGTERM (the process runner takes what arrived, then destroys the node) write the
summary and the footer; the launcher stops the recorder's process after the others, so their
taps' last batches are in the file. A chunk
is closed and pushed to the operating system when it holds ``chunk_size`` bytes or is
``flush_period`` seconds old, so after a SIGKILL every chunk but the open one reads back: with
the defaults a killed recording loses at most its last second.

    omni-node recorder --ros-args -p path:=match.mcap -p "exclude:=['.*/image$']"
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import resource
import socket
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from std_srvs.srv import Trigger

from omni_bringup import mcap_io
from omni_runtime import intra, matching, qos, tap
from omni_runtime.cdr import serialize
from omni_runtime.node import OmniNode
from omni_runtime.params import Param, ParameterError
from omni_runtime.process import NodeSpec

__all__ = ["RecorderNode", "git_revision", "message_class", "provenance", "qos_to_dict",
           "recorder_command", "recorder_spec"]

_ROOT = Path(__file__).resolve().parents[1]
_OWN = (tap.PREFIX, matching.TOPIC)
"""The stack's own hidden topics, never recorded: the taps' and the processes' matches."""


def git_revision(root: Path = _ROOT) -> str:
    """``<commit>`` of the source tree (``-dirty`` when it has uncommitted changes), or
    ``unknown`` outside a git checkout."""
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{rev}-dirty" if dirty else rev


def qos_to_dict(profile: QoSProfile) -> dict[str, Any]:
    """An rclpy profile (as a publisher offers it) in the words of ``offered_qos_profiles``."""
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": profile.deadline.nanoseconds,
        "lifespan": profile.lifespan.nanoseconds,
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": profile.liveliness_lease_duration.nanoseconds,
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def provenance(specs: Sequence[NodeSpec] = (), seed: int | None = None,
               **extra: Any) -> dict[str, Any]:
    """Metadata for :func:`recorder_spec` from the node specs of a run: ``seed``,
    ``parameters`` (node -> parameters) and ``nodes`` (the specs, from which ``omni-replay
    rerun`` re-creates a node as it ran), plus ``extra``."""
    nodes = [{"cls": s.cls, "name": s.name, "namespace": s.namespace,
              "parameters": dict(s.parameters), "group": s.group} for s in specs]
    params = {f"{s.namespace.rstrip('/')}/{s.name}": dict(s.parameters) for s in specs}
    return {"seed": "" if seed is None else seed, "parameters": params, "nodes": nodes, **extra}


def recorder_spec(path: str, topics: Sequence[str] = (), exclude: Sequence[str] = (),
                  metadata: Mapping[str, Any] | None = None) -> NodeSpec:
    """The recorder as a node spec in its own process (group ``recorder``): ``topics`` to
    record (empty: every topic), ``exclude`` regexes, ``metadata`` (JSON-serialisable
    provenance: seed, parameters, the node specs of the run ...) for the ``omni_soccer``
    record."""
    params: dict[str, Any] = {"path": str(path),
                              "metadata_json": json.dumps(dict(metadata or {}), default=str)}
    if topics:
        params["topics"] = [str(t) for t in topics]
    if exclude:
        params["exclude"] = [str(e) for e in exclude]
    return NodeSpec("omni_bringup.recorder:RecorderNode", "recorder", "", params,
                    group="recorder")


def _ros_value(value: Any) -> str:
    """A Python value as the YAML of a ``-p name:=value`` argument (strings quoted)."""
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_ros_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def recorder_command(path: str | Path, **params: Any) -> list[str]:
    """The command line of a recorder process writing ``path`` with ``params`` (Python
    values), e.g. for a test or a script that runs it beside a match."""
    cmd = [sys.executable, "-m", "omni_bringup.node_main", "recorder", "--ros-args",
           "-p", f"path:={_ros_value(str(path))}"]
    for key, value in params.items():
        cmd += ["-p", f"{key}:={_ros_value(value)}"]
    return cmd


LOOK_BACKOFF = 8
"""A look at the graph that finds no new topic doubles the time to the next one, up to this many
times ``discovery_period`` (4 s at the default 0.5 s); one that finds one, or a tap's new
endpoints, brings it back to ``discovery_period``. A look is the graph's topic list and the
publishers of each topic not recorded yet: 3-5 ms of the recorder's main thread in a 4v4
match, two a second for nothing once the match's topics are all recorded (about a sixth of
that thread's work, py-spy). A publisher that is not a tap's (a team's own node) joining a
running match is found within 4 s instead of 0.5 s."""


class RecorderNode(OmniNode):
    """Subscribes raw to the topics to record, or takes them from the taps, and writes them
    into ``path`` (module docstring)."""

    TAPPED = False  # its own publications are few, and a tap of it would feed itself

    PARAMS = (
        Param("path", "recording.mcap", "output MCAP file", read_only=True),
        Param("topics", [], "topics to record, exact names; empty: every topic discovered",
              read_only=True),
        Param("exclude", [], "regular expressions (re.search) of topics not to record",
              read_only=True),
        Param("compression", mcap_io.default_compression(), "chunk compression",
              choices=mcap_io.COMPRESSIONS, read_only=True),
        Param("chunk_size", 4 * 1024 * 1024, "a chunk is closed at this many bytes",
              min=4096, max=1 << 30, read_only=True),
        Param("flush_period", 1.0, "a chunk is closed at this age (wall seconds): what a "
              "SIGKILL can lose", min=0.01, max=60.0, read_only=True),
        Param("metadata_json", "{}", "provenance (a JSON object: seed, parameters ...) for the "
              "omni_soccer metadata record", read_only=True),
        Param("discovery_period", 0.5, "seconds between two looks for new topics",
              min=0.05, max=60.0),
        Param("queue_depth", 1000, "subscription queue per topic (keep last)", min=1,
              max=100000, read_only=True),
        Param("tap", True, "take a topic from the processes' taps (omni_runtime.tap) when "
              "every publisher of it is a tap's, instead of subscribing to it", read_only=True),
        Param("tap_wait", 30.0, "wall seconds a new topic waits for the tap of its "
              "publishers' process to name them (then it is subscribed to)",
              min=0.0, max=300.0, read_only=True),
        Param("batch_period", 0.2, "wall seconds between two rounds that take what arrived "
              "(0: a round per wake-up, which costs a wait set per message); log times are "
              "DDS reception times, so a later take changes none", min=0.0, max=1.0,
              read_only=True),
        Param("start_paused", False, "start paused: nothing is written until ~/resume",
              read_only=True),
    )

    def __init__(self, name: str = "recorder", **kw: Any) -> None:
        super().__init__(name, **kw)
        p = self.params
        fqn = self.get_fully_qualified_name()
        for key in ("topics", "exclude"):
            if not all(isinstance(v, str) for v in p[key]):
                raise ParameterError(f"{fqn}: parameter '{key}': value {p[key]!r} is not "
                                     "allowed; allowed: a list of strings")
        try:
            self._exclude = [re.compile(e) for e in p["exclude"]]
        except re.error as err:
            raise ParameterError(f"{fqn}: parameter 'exclude': {err.pattern!r} is not a "
                                 f"regular expression ({err})") from None
        try:
            extra = json.loads(p["metadata_json"])
            if not isinstance(extra, dict):
                raise ValueError("not a JSON object")
        except ValueError as err:
            raise ParameterError(f"{fqn}: parameter 'metadata_json': {err}; allowed: a JSON "
                                 "object") from None
        self._started = time.monotonic()
        self._started_ns = time.time_ns()
        self._wanted = set(p["topics"])
        self.spin_period = p["batch_period"]  # read by omni_runtime.process.run_nodes
        try:
            self.writer = mcap_io.McapWriter(
                p["path"], compression=p["compression"], chunk_size=p["chunk_size"],
                flush_period=p["flush_period"], library=f"omni-soccer recorder ({fqn})")
        except mcap_io.RecordingError as err:
            raise ParameterError(f"{fqn}: parameter 'path': {err}") from None
        self.writer.add_metadata(mcap_io.METADATA_NAME, self._provenance(extra))
        self.recorded: dict[str, int] = {}  # topic -> channel id
        self.write_errors = 0
        #: the pauses: [start, end] wall-clock (system) ns, end None while paused
        self.pauses: list[list[int | None]] = []
        if p["start_paused"]:
            self.pauses.append([0, None])  # from before any message
        self.create_service(Trigger, "~/pause", functools.partial(self._on_pause, True))
        self.create_service(Trigger, "~/resume", functools.partial(self._on_pause, False))
        self._subs: list[Any] = []
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._taps = _Taps(self) if p["tap"] else None
        #: seconds to the next look at the graph (discovery_period, more while nothing new)
        self.look_period = p["discovery_period"]
        self._discover_timer = self.create_timer(self.look_period, self.discover, clock=steady)
        self.create_timer(min(0.25, p["flush_period"] / 2.0), self.writer.maybe_flush,
                          clock=steady)
        self.discover()

    def _provenance(self, extra: Mapping[str, Any]) -> dict[str, str]:
        out = {
            "git_revision": git_revision(),
            "profile": mcap_io.PROFILE,
            "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "recorder": json.dumps({k: self.params[k] for k in (
                "topics", "exclude", "compression", "chunk_size", "flush_period")}),
            "seed": "",
            "parameters": "{}",
        }
        for key, value in extra.items():
            out[str(key)] = value if isinstance(value, str) else json.dumps(value, default=str)
        return out

    @property
    def paused(self) -> bool:
        return bool(self.pauses) and self.pauses[-1][1] is None

    def set_paused(self, paused: bool) -> bool:
        """Pause or resume the writing (module docstring); False when it already was so."""
        if paused == self.paused:
            return False
        now = time.time_ns()
        if paused:
            self.pauses.append([now, None])
        else:
            self.pauses[-1][1] = now
        if self._taps is not None:
            self._taps.send_request()  # nothing while paused, the tapped topics again after
        self.get_logger().info("paused" if paused else "resumed")
        return True

    def _on_pause(self, paused: bool, _request: Any, response: Any) -> Any:
        response.success = self.set_paused(paused)
        response.message = ("paused" if paused else "recording") + (
            "" if response.success else " already")
        return response

    def in_pause(self, first: int, last: int | None = None) -> bool:
        """Whether a message of log time ``first`` (wall-clock ns) falls in a pause; with
        ``last``, whether any time from ``first`` to ``last`` does."""
        last = first if last is None else last
        return any(start <= last and (end is None or first < end)  # type: ignore[operator]
                   for start, end in self.pauses)

    def wants(self, topic: str) -> bool:
        if self._wanted and topic not in self._wanted:
            return False
        return not any(e.search(topic) for e in self._exclude)

    def discover(self) -> None:
        """Record every new topic to record that has a publisher: from the taps when they
        serve every publisher of it, else by subscribing to it (module docstring); then pace
        the looks (:meth:`look_often`, :data:`LOOK_BACKOFF`)."""
        if self.writer.closed:
            return
        taps = self._taps
        if taps is not None:
            taps.new_look()
        news = False  # a topic recorded, or one waiting for its tap
        for topic, types in self.get_topic_names_and_types():
            if topic in self.recorded or topic.startswith(_OWN) or not self.wants(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: no offered QoS to match yet
            news = True
            from_taps = False
            if taps is not None:
                verdict = taps.decide(topic, infos)
                if verdict is None:
                    continue  # a tap may yet name its publishers
                from_taps = verdict
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has several types {types}: recording "
                                          f"{type_name}")
            offered = [qos_to_dict(i.qos_profile) for i in infos
                       if i.topic_type == type_name] or [qos_to_dict(infos[0].qos_profile)]
            try:
                cid = self.writer.channel(topic, type_name, mcap_io.qos_yaml(offered))
            except mcap_io.RecordingError as err:
                self.get_logger().error(f"not recording {topic}: {err}")
                self.recorded[topic] = -1
                continue
            if taps is not None and from_taps:
                taps.add(topic, type_name, offered, cid, len(infos))
                self.recorded[topic] = cid
            else:
                self.subscribe(topic, type_name, offered, cid)
        if taps is not None:
            taps.recheck()
            if taps.asked() != taps.requested:
                taps.send_request()  # once for all that changed
            matches = matching.for_context(self.context)
            if matches is not None:  # a lockstep start waits while a topic is undecided
                matches.set_pending(self.get_fully_qualified_name(), bool(taps.first_seen))
        base = self.params["discovery_period"]
        self._pace(base if news else min(2.0 * self.look_period, LOOK_BACKOFF * base))

    def look_often(self) -> None:
        """Look at the graph again within ``discovery_period``, and so on until a look finds
        nothing new (a tap's new endpoints: a process of the stack has come or changed)."""
        if self.look_period != self.params["discovery_period"]:
            self._pace(self.params["discovery_period"])
            self._discover_timer.reset()  # a shorter period counts from the next call only

    def _pace(self, period: float) -> None:
        if period != self.look_period:
            self.look_period = period
            self._discover_timer.timer_period_ns = int(period * 1e9)

    def subscribe(self, topic: str, type_name: str, offered: Sequence[Mapping[str, Any]],
                  cid: int) -> None:
        """Record ``topic`` into channel ``cid`` by a raw subscription."""
        msg_type = message_class(type_name)
        if msg_type is None:
            self.get_logger().error(f"not recording {topic}: type {type_name} not importable")
            self.recorded[topic] = -1
            return
        # no QoS event handlers (rclpy's default: two per subscription, each a waitable
        # of every round): the requested QoS is one every publisher seen offers
        self._subs.append(self.create_subscription(
            msg_type, topic, functools.partial(self._on_message, cid),
            self._request_qos(offered), raw=True,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False)))
        self.recorded[topic] = cid

    def _request_qos(self, offered: Sequence[Mapping[str, Any]]) -> QoSProfile:
        reliable = all(o["reliability"] == "reliable" for o in offered)
        latched = mcap_io.latched(offered)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.params["queue_depth"],
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))

    def _on_message(self, channel_id: int, data: bytes, info: Mapping[str, Any]) -> None:
        """One raw message as rclpy takes it (``info``: rmw's message info, integers); run
        for every recorded message, so it does only what the file needs."""
        if self.writer.closed:
            return
        try:
            log_time = info["received_timestamp"] or time.time_ns()
            sequence = info["publication_sequence_number"] & 0xFFFFFFFF
        except (KeyError, TypeError) as err:
            self._write_failed(err)
            return
        if not (self.pauses and self.in_pause(log_time)):
            self.write(channel_id, data, log_time, sequence)

    def write(self, channel_id: int, data: bytes | memoryview, log_time: int,
              sequence: int = 0) -> bool:
        """One message into the file (publish time: its stamp, :meth:`mcap_io.McapWriter.write`); a
        write that fails is counted and logged, and gives False."""
        try:
            self.writer.write(channel_id, data, log_time, None, sequence)
        except (OSError, ValueError, TypeError) as err:
            self._write_failed(err)
            return False
        return True

    def _write_failed(self, err: Exception) -> None:
        self.write_errors += 1
        self.get_logger().error(f"write failed: {err!r}", throttle_duration_sec=2.0)

    def diagnostic_values(self) -> dict[str, str]:
        out = {"topics": str(sum(1 for c in self.recorded.values() if c >= 0)),
               "messages": str(self.writer.messages),
               "bytes": str(self.writer.bytes),
               "write errors": str(self.write_errors),
               "paused": "yes" if self.paused else "no"}
        if self._taps is not None:
            out.update({"topics from taps": str(len(self._taps.topics)),
                        "messages from taps": str(self._taps.messages),
                        "refused batches": str(self._taps.refused),
                        "taps CPU s": f"{sum(self._taps.cpu_ns.values()) / 1e9:.3f}"})
        return out

    def publish_diagnostics(self) -> None:
        """Its status as every node's; while ``/diagnostics`` comes from the taps, the
        recorder writes its own status into the file itself (:data:`SELF_WRITTEN`)."""
        entry = self._taps.topics.get(DIAGNOSTICS) if self._taps is not None else None
        if entry is None or self.writer.closed:
            super().publish_diagnostics()
            return
        msg = self.diagnostics_message()
        if intra.has_readers(self._diag_pub):
            self._diag_pub.publish(msg)
        if not self.paused:
            self.write(entry[0], serialize(msg), time.time_ns())

    def cost(self) -> dict[str, str]:
        """What the recording cost so far: the CPU time of the recorder's process (all its
        threads, user and system, from its start), the taps' in the processes it took batches
        from (:attr:`omni_runtime.tap.Tap.cpu_ns`, their spinning threads), and the recorder's
        wall time; s. Written into the file as it closes (``mcap_io.COST_METADATA_NAME``), so
        a recording says what it cost its match."""
        ru = resource.getrusage(resource.RUSAGE_SELF)
        taps = self._taps.cpu_ns if self._taps is not None else {}
        return {"recorder_process_cpu_s": f"{ru.ru_utime + ru.ru_stime:.3f}",
                "taps_cpu_s": f"{sum(taps.values()) / 1e9:.3f}",
                "tap_sources": str(len(taps)),
                "taps": json.dumps({k: round(v / 1e9, 4) for k, v in sorted(taps.items())}),
                "wall_s": f"{time.monotonic() - self._started:.3f}"}

    def pause_record(self) -> dict[str, str]:
        """The pauses as the file keeps them: how many, the wall seconds paused, and each as
        [start, end] wall-clock ns (a start of 0: paused from the start; an end of null: paused
        to the end)."""
        now = time.time_ns()
        starts = [start or self._started_ns for start, _ in self.pauses]
        ends = [end or now for _, end in self.pauses]
        return {"pauses": str(len(self.pauses)),
                "paused_s": f"{sum(e - s for s, e in zip(starts, ends, strict=True)) / 1e9:.3f}",
                "intervals_ns": json.dumps(self.pauses)}

    def close(self) -> None:
        """Finish the file: last chunk, summary, footer."""
        if self._taps is not None:
            self._taps.release()
        if not self.writer.closed:
            try:
                if self.pauses:
                    self.writer.add_metadata(mcap_io.PAUSES_METADATA_NAME, self.pause_record())
                self.writer.add_metadata(mcap_io.COST_METADATA_NAME, self.cost())
                self.writer.close()
            except (OSError, ValueError) as err:
                self.get_logger().error(f"finishing {self.writer.path} failed: {err}")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


DIAGNOSTICS = "/diagnostics"
SELF_WRITTEN = frozenset({DIAGNOSTICS})
"""Topics the recorder publishes on and writes its own messages of into the file (its process
has no tap): its publisher does not keep them from the taps. Every node reports on
``/diagnostics`` once a second, some fifty messages a second in a match; subscribed to for the
recorder's one publisher, each went through DDS to it."""
RECHECKED = 16
"""Tapped topics whose publishers one discovery round looks at (in turn)."""
_SOON = 0.05
"""Wall seconds from a tap's new endpoints to the look at the graph they call for."""


class _Taps:
    """The recorder's side of :mod:`omni_runtime.tap`: which topics come from the taps, the
    request that says so, and the batches (module docstring)."""

    def __init__(self, node: RecorderNode) -> None:
        from omni_msgs.msg import TapBatch, TapRequest

        self.node = node
        self.fqn = node.get_fully_qualified_name()
        self.id = f"{socket.gethostname()}/{os.getpid()}{self.fqn}"
        self.wait = float(node.params["tap_wait"])
        #: tapped topic -> (channel id, type, offered QoS, publishers when last checked)
        self.topics: dict[str, tuple[int, str, Sequence[Mapping[str, Any]], int]] = {}
        #: topic that went over to a subscription -> (channel id, wall ns of the change): a
        #: tap's message of it published before that is still written, none after
        self.cut: dict[str, tuple[int, int]] = {}
        #: participant of a tap -> its endpoints, its made nodes, its nodes being made
        self.sources: dict[str, tuple[Counter[str], set[str], set[str]]] = {}
        self.first_seen: dict[str, float] = {}  # topics waiting for their publishers' taps
        self.messages = 0
        self.refused = 0
        self.cpu_ns: dict[str, int] = {}  # source -> its tap's CPU so far (its last batch's)
        self._recheck_at = 0
        self._request_type = TapRequest
        self.requested: tuple[str, ...] = ()
        self._pub = node.create_publisher(TapRequest, tap.REQUEST_TOPIC, qos.LATCHED)
        quiet = SubscriptionEventCallbacks(use_default_callbacks=False)
        node.create_subscription(TapBatch, tap.BATCH_TOPIC, self.on_batch, tap.BATCH_QOS,
                                 event_callbacks=quiet)
        node.create_subscription(TapBatch, tap.ENDPOINTS_TOPIC, self.on_endpoints,
                                 qos.ANNOUNCEMENTS, event_callbacks=quiet)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0, self.send_request, clock=steady)
        #: the processes with a tap (participants), looked up once per look at the graph, and
        #: again for a participant not in it (:meth:`has_tap`)
        self._participants: set[str] | None = None
        self._looked_up: set[str] = set()  # participants looked up again in this look
        # a look at the graph soon after new endpoints: one for all the announcements of a
        # round (a match's start brings some hundred, and a look at every one walked the graph
        # for every undecided topic each time: most of the recorder's CPU in a match)
        self._soon = node.create_timer(_SOON, self._look_soon, clock=steady)
        self._soon.cancel()

    def new_look(self) -> None:
        """The graph may have changed since the last look (:meth:`RecorderNode.discover`)."""
        self._participants = None
        self._looked_up.clear()

    def has_tap(self, participant: str) -> bool:
        """Whether the graph shows a tap in ``participant``'s process. A participant not in the
        look's list is looked up again (once a look): a look reads each topic's publishers
        after the list, and a process discovered in between showed its publishers without its
        tap, which made its topics subscriptions for good (seen: 15 topics, one robot's, in a
        match, some 500 messages a sim second through DDS to the recorder). Its tap's publisher
        is made before its nodes' (omni_runtime.node), so the graph shows it first."""
        if self._participants is None or (participant not in self._participants
                                          and participant not in self._looked_up):
            if self._participants is not None:
                self._looked_up.add(participant)
            self._participants = {tap.participant_of(i) for i in
                                  self.node.get_publishers_info_by_topic(tap.ENDPOINTS_TOPIC)}
        return participant in self._participants

    def _look_soon(self) -> None:
        self._soon.cancel()
        self.node.discover()

    def _verdict(self, topic: str, infos: Sequence[Any]) -> bool | None:
        """True: the taps serve every publisher of ``topic``; False: a publisher is of a process
        without a tap (the graph shows none there), or of a made node its tap does not serve;
        None: its process's tap has not been heard yet, its node is still being made, or its
        tap spoke and is gone from the graph (the process is going away)."""
        need: Counter[tuple[str, str]] = Counter(
            (tap.participant_of(i), f"{i.node_namespace.rstrip('/')}/{i.node_name}")
            for i in infos)
        verdict: bool | None = True
        for (participant, node), n in need.items():
            if node == self.fqn and topic in SELF_WRITTEN:
                continue  # the recorder's own (in its process: the graph's name is unique)
            if not self.has_tap(participant):
                if participant in self.sources:
                    # its tap spoke, but the graph no longer shows it: the process is going
                    # away (seen at a match's end: its tap's publisher gone, its nodes' still
                    # there), and a subscription now would cut the topic from every other
                    # process's tap: /diagnostics lost the last messages of the others
                    verdict = None
                    continue
                return False
            said = self.sources.get(participant)
            if said is None:
                verdict = None  # its endpoints are on their way
                continue
            endpoints, made, _ = said
            if endpoints[f"{topic} {node}"] >= n:
                continue
            if node in made:
                return False
            verdict = None  # being made
        return verdict

    def decide(self, topic: str, infos: Sequence[Any]) -> bool | None:
        """Whether a new topic comes from the taps (True), by a subscription (False), or not
        yet decided (None, for up to ``tap_wait``: see :meth:`_verdict`)."""
        if any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            return False  # latched: the kept value comes only by a subscription
        verdict = self._verdict(topic, infos)
        if verdict is None:
            now = time.monotonic()
            if now - self.first_seen.setdefault(topic, now) < self.wait:
                return None
            self.node.get_logger().warning(f"{topic}: no tap named its publishers within "
                                           f"{self.wait:g} s; subscribing")
            verdict = False
        self.first_seen.pop(topic, None)
        return verdict

    def add(self, topic: str, type_name: str, offered: Sequence[Mapping[str, Any]], cid: int,
            publishers: int) -> None:
        self.topics[topic] = (cid, type_name, offered, publishers)

    def recheck(self) -> None:
        """A tapped topic with a publisher no tap serves goes over to a subscription (a new
        publisher in a process with a tap gets the latched request as it joins). A call looks
        at :data:`RECHECKED` topics in turn: counting a topic's publishers walks the graph,
        and all of a match's 117 every discovery took 12 % of the recorder's time."""
        topics = list(self.topics.items())
        if not topics:
            return
        start = self._recheck_at % len(topics)
        self._recheck_at = start + RECHECKED
        for k in range(min(RECHECKED, len(topics))):
            topic, (cid, type_name, offered, publishers) = topics[(start + k) % len(topics)]
            count = self.node.count_publishers(topic)
            if count == publishers:
                continue
            verdict = self._verdict(topic, self.node.get_publishers_info_by_topic(topic))
            if verdict is None:
                continue  # a tap's process still being made: its tap has our request
            if verdict:
                self.topics[topic] = (cid, type_name, offered, count)
                continue
            self.node.get_logger().info(f"{topic}: a publisher no tap serves; subscribing")
            del self.topics[topic]
            self.cut[topic] = (cid, time.time_ns())
            self.node.subscribe(topic, type_name, offered, cid)

    def asked(self) -> tuple[str, ...]:
        """The topics to ask the taps for: the tapped ones, none while paused."""
        return () if self.node.paused else tuple(sorted(self.topics))

    def send_request(self) -> None:
        """The tapped topics (on every change, and once a second: a tap drops a request not
        renewed)."""
        topics = self.asked()
        if topics or self.requested:
            self._pub.publish(self._request_type(recorder=self.id, topics=list(topics)))
        self.requested = topics

    def release(self) -> None:
        """An empty request: the taps stop keeping messages for this recorder."""
        if self.topics and self.node.context.ok():
            self.topics.clear()
            self.send_request()

    def on_endpoints(self, msg: Any) -> None:
        """A tap's list of the publishers it serves."""
        participant = str(msg.source).rpartition("/")[2]
        self.sources[participant] = (Counter(str(e) for e in msg.endpoints),
                                     {str(n) for n in msg.nodes}, {str(n) for n in msg.pending})
        if self.first_seen and self._soon.is_canceled():
            self._soon.reset()  # topics waiting for these endpoints
        self.node.look_often()

    def on_batch(self, msg: Any) -> None:
        """The messages of one batch on tapped topics into the file."""
        source = str(msg.source)
        topics, sizes = msg.topics, msg.sizes
        if not (len(msg.log_times) == len(msg.sequences) == len(sizes) == len(topics)) \
                or sum(sizes) != len(msg.data):
            self.refused += 1
            self.node.get_logger().error(
                f"batch {msg.seq} of {source}: {len(topics)} topics, {len(msg.log_times)} "
                f"times, {len(msg.sequences)} sequences, {len(sizes)} sizes, "
                f"{len(msg.data)} bytes for {sum(sizes)}: refused", throttle_duration_sec=2.0)
            return
        self.cpu_ns[source] = int(msg.cpu_ns)
        node = self.node
        if node.writer.closed:
            return
        data = memoryview(msg.data)
        tapped, cut = self.topics, self.cut
        times = msg.log_times
        # a pause over some of the batch: those messages are left out (module docstring)
        paused = bool(node.pauses) and len(times) > 0 and node.in_pause(min(times), max(times))
        offset = 0
        for topic, log_time, sequence, size in zip(topics, times, msg.sequences, sizes,
                                                   strict=True):
            end = offset + size
            if paused and node.in_pause(log_time):
                offset = end
                continue
            entry = tapped.get(topic)
            if entry is not None:
                cid = entry[0]
            else:
                late = cut.get(topic)
                cid = late[0] if late is not None and log_time < late[1] else 0
            if cid > 0 and node.write(cid, data[offset:end], log_time, sequence):
                self.messages += 1
            offset = end


def message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``, or None when it cannot be imported."""
    package, _, name = type_name.replace("/msg/", "/").partition("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError, ValueError):
        return None
