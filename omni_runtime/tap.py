"""Taps: a recorder takes what a process's nodes publish from the process itself, in batches.

Why: a recorder that subscribes to every topic is one more DDS reader of every message. Measured
in a 4v4 match (``bench/bench_recording.py``, 4382 recorded messages per sim second), that cost
about 100 us a message: 28 us in the recorder's main thread, 56 us in its Fast DDS threads, and
the writer's delivery to one more reader besides. No per-message reader gets near 10 us on this
machine, so the messages of a process travel to the recorder together instead.

How:

- Every process run by :func:`omni_runtime.process.run_nodes` has a :class:`Tap`
  (``OMNI_TAP=0`` turns it off), attached to its first node that is not a recorder. It
  publishes :data:`BATCH_TOPIC` (``omni_msgs/TapBatch``) and listens to :data:`REQUEST_TOPIC`
  (``omni_msgs/TapRequest``, latched), hidden topics.
- A recorder (``omni_bringup.recorder``) asks for the topics it takes from taps. From then on,
  every message the process's nodes publish on such a topic is serialized once
  (:func:`omni_runtime.cdr.serialize`: this project's writers where they have one, else
  ``rclpy.serialization``; the same bytes go on to DDS when a reader in another process wants
  them, so nothing is serialized twice) and kept with its wall-clock time and its publisher's
  count. Every :data:`PERIOD` (wall time) the kept messages go out in one ``TapBatch``: at the end
  of the first executor round that comes that long after the last batch
  (:class:`~omni_runtime.executor.LeanExecutor` calls :meth:`Tap.after_round`), so a busy
  process sends its batches on rounds it runs anyway, and otherwise on the tap's own timer every
  :data:`IDLE_PERIOD`. (A 10 Hz timer, as before, woke every process of a recorded 4v4 match ten
  times a wall second besides its 100 Hz rounds.)
- The tap latches the list of every publisher it could serve (topic and node) on
  :data:`ENDPOINTS_TOPIC` whenever it changes, with the process's nodes, made or still being
  made. From it the recorder decides per topic: it taps a topic when every publisher of it in
  the graph is such an endpoint, waits while a publisher's node is still being made, and
  else subscribes to it as before.
- A latched (transient-local) publisher is never tapped: the recorder subscribes to latched
  topics, and so gets the value published before it joined.
- Without a live request (no recorder matched, or its request not renewed for
  :data:`REQUEST_TIMEOUT` while no recorder's batch reader is matched), nothing is serialized or
  kept, and once the endpoints are announced the tap's timer is cancelled: a request or a new
  endpoint starts it again. (It ran at 10 Hz all the time before: a third of a robot process's
  executor rounds in an unrecorded 4v4 match ran no callback but a timer's, each a wake of the
  process.)

Limits: a process killed by SIGKILL loses the messages it published since its last batch (at
most :data:`PERIOD` in a process whose rounds come that often, as a match's all do; at most
:data:`IDLE_PERIOD` in one that has hardly anything to do, and so to send); a process stopped by
SIGINT sends them when its nodes are destroyed.
"""

from __future__ import annotations

import os
import socket
import time
from array import array
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from omni_runtime import qos
from omni_runtime.cdr import serialize
from omni_runtime.per_context import PerContext

__all__ = ["BATCH_QOS", "BATCH_TOPIC", "ENDPOINTS_TOPIC", "IDLE_PERIOD", "PERIOD", "PREFIX",
           "REQUEST_TIMEOUT", "REQUEST_TOPIC", "Tap", "enable", "for_context", "participant_of"]

PREFIX = "/_tap/"
"""The taps' own (hidden) topics start with it; a recorder never records them."""
BATCH_TOPIC = PREFIX + "batch"
ENDPOINTS_TOPIC = PREFIX + "endpoints"
REQUEST_TOPIC = PREFIX + "request"
PERIOD = 0.25
"""Wall seconds between two batches of a busy process (at the end of its rounds). With 0.1, a
recorded 20 s per-robot match (bench_recording, same hour) cost the taps 1.00 CPU s and the
recorder's DDS threads 0.73, against 0.66 and 0.59 with this: a batch has a cost of its own,
whatever it holds."""
IDLE_PERIOD = 1.0
"""Wall seconds of the tap's timer, which sends what the rounds did not."""
CLOSE_WAIT = 2.0
"""Wall seconds a stopping process waits for its last batch to be acknowledged."""
REQUEST_TIMEOUT = 3.0
"""A recorder's request not renewed for this many wall seconds is dropped, once no recorder's
batch reader is matched. While one is, a late renewal is a starved recorder (or a starved process
here), not a gone one: the fault test's per-node match lost one tick of the simulator's topics
after the simulator stalled 2.1 s, most likely as its next flush dropped the request before the
renewal waiting in its queue was taken. A SIGKILLed recorder's reader goes with its participant's
lease."""
MAX_UNSENT = 20_000
"""Messages kept at most while no recorder's batch reader is matched (then they are dropped)."""
BATCH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""The batches: 50 s of them wait for a recorder that falls behind."""
# the endpoints and the requests are latched (qos.LATCHED; their readers qos.ANNOUNCEMENTS)

_taps: PerContext[Tap] = PerContext(lambda: Tap())
enable = _taps.enable
for_context = _taps.get


def participant_of(info: Any) -> str:
    """The DDS participant (the process) of an endpoint of the graph (rclpy's
    ``TopicEndpointInfo``): its GUID prefix, the first 12 bytes of the endpoint's GID, in hex."""
    return bytes(info.endpoint_gid[:12]).hex()


class Tap:
    """The messages of one process on the requested topics, sent in batches (module docstring)."""

    def __init__(self) -> None:
        #: "<hostname>/<pid>/<participant>" (participant: :func:`participant_of`, from attach)
        self.source = f"{socket.gethostname()}/{os.getpid()}"
        #: topics some live recorder asked for; read by every tapped publish
        self.wanted: frozenset[str] = frozenset()
        self._requests: dict[str, tuple[float, frozenset[str]]] = {}
        self._endpoints: dict[int, str] = {}  # id(publisher) -> "topic node"
        self._nodes: dict[str, bool] = {}  # fully qualified name -> made
        self._changed = True  # endpoints or nodes changed since they were last announced
        # per kept message: topic, wall time (ns), sequence, and its CDR bytes or the message
        # itself (serialized at the flush)
        self._kept: list[tuple[str, int, int, Any]] = []
        self._seq = 0
        #: CPU ns of the spinning thread in the flushes so far (sent in every batch: what the
        #: tap costs its process, which the recorder writes into the file at its close)
        self.cpu_ns = 0
        self._flushed = 0.0  # time.monotonic() of the last flush
        self._sent = False  # a batch went out (its process waits for it as it stops)
        self._node: Node | None = None
        self._pub: Any = None
        self._timer: Any = None

    # -- the process side -----------------------------------------------------------------
    def attach(self, node: Node) -> None:
        """Make the tap's publisher, subscription and timer on ``node`` (the first one only).
        rclpy's own ``create_*`` are called, so these are neither tapped nor intra-process."""
        if self._node is not None:
            return
        from omni_msgs.msg import TapBatch, TapRequest

        self._node = node
        self._batch_type = TapBatch
        self._pub = Node.create_publisher(node, TapBatch, BATCH_TOPIC, BATCH_QOS)
        self._endpoints_pub = Node.create_publisher(node, TapBatch, ENDPOINTS_TOPIC, qos.LATCHED)
        self.source += "/" + next(  # the DDS participant, as the graph shows its endpoints
            (participant_of(i) for i in node.get_publishers_info_by_topic(ENDPOINTS_TOPIC)
             if i.node_name == node.get_name() and i.node_namespace == node.get_namespace()),
            "")
        Node.create_subscription(node, TapRequest, REQUEST_TOPIC, self._on_request,
                                qos.ANNOUNCEMENTS)
        self._timer = node.create_timer(IDLE_PERIOD, self.flush,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def add_endpoint(self, publisher: Any, topic: str, node_name: str) -> None:
        self._endpoints[id(publisher)] = f"{topic} {node_name}"
        self._change()

    def remove_endpoint(self, publisher: Any) -> None:
        if self._endpoints.pop(id(publisher), None) is not None:
            self._change()

    def _change(self) -> None:
        self._changed = True
        self._wake()

    def _wake(self) -> None:
        """Start the flushes again (module docstring: the timer stops while idle)."""
        if self._timer is not None and self._timer.is_canceled():
            self._timer.reset()

    def node_started(self, name: str) -> None:
        """Node ``name`` is being made (``OmniNode``, before its own publishers): a recorder
        waits for its endpoints."""
        self._nodes[name] = False
        self._changed = True
        self.announce()

    def node_made(self, name: str) -> None:
        """Node ``name`` is made (``run_nodes``): its endpoints are all known."""
        self._nodes[name] = True
        self._changed = True
        self.announce()

    def announce(self) -> None:
        """Latch the endpoints and the nodes when they changed (sent before the executor
        spins: a recorder learns them as soon as it matches)."""
        if self._node is None or not self._changed:
            return
        self._changed = False
        self._seq += 1
        self._endpoints_pub.publish(self._batch_type(
            source=self.source, seq=self._seq, endpoints=sorted(self._endpoints.values()),
            nodes=sorted(n for n, made in self._nodes.items() if made),
            pending=sorted(n for n, made in self._nodes.items() if not made)))

    def keep(self, topic: str, data: Any, sequence: int) -> None:
        """One published message of a wanted topic: its CDR bytes, or the message itself,
        serialized at the next flush (published messages are never changed: omni_runtime.intra's
        rule). Serializing a batch's messages together, type after type, costs less than one by
        one between the callbacks, where every serialization runs with cold caches."""
        self._kept.append((topic, time.time_ns(), sequence & 0xFFFFFFFF, data))

    def _on_request(self, msg: Any) -> None:
        recorder = str(msg.recorder)
        topics = frozenset(str(t) for t in msg.topics)
        if topics:
            self._requests[recorder] = (time.monotonic(), topics)
            self._wake()
        else:
            self._requests.pop(recorder, None)
        self._update_wanted()

    def _update_wanted(self) -> None:
        now = time.monotonic()
        stale = [r for r, (renewed, _) in self._requests.items()
                 if now - renewed > REQUEST_TIMEOUT]
        if stale and not (self._pub is not None and self._pub.get_subscription_count() > 0):
            for recorder in stale:  # no recorder's reader left (REQUEST_TIMEOUT)
                del self._requests[recorder]
        self.wanted = frozenset().union(*(t for _, t in self._requests.values()))

    def after_round(self) -> None:
        """The end of an executor round: send what was kept if :data:`PERIOD` has passed since
        the last batch (module docstring)."""
        if self._kept and time.monotonic() - self._flushed >= PERIOD:
            self.flush()

    def flush(self) -> None:
        """Send what was kept (a request that lapsed since does not take back what was kept
        under it), and the endpoints when due. While no recorder's batch reader is matched,
        what was kept waits as long as a request is live (a recorder's request can arrive
        before its batch reader matches, and dropping what was kept then would lose its first
        batches), up to :data:`MAX_UNSENT` messages; without a live request it is dropped, no
        one asked for it any longer."""
        if self._pub is None:
            return
        start = time.thread_time_ns()
        try:
            self._flush()
        finally:
            self.cpu_ns += time.thread_time_ns() - start

    def _flush(self) -> None:
        self._flushed = time.monotonic()
        self.announce()
        self._update_wanted()
        matched = self._pub.get_subscription_count() > 0
        if not matched and (not self.wanted or len(self._kept) > MAX_UNSENT):
            self._kept = []
        if not self._kept or not matched:
            if not self.wanted and not self._changed and self._timer is not None:
                self._timer.cancel()  # idle: nothing to send until a request or an endpoint
            return
        topics, times, sequences, kept = zip(*self._kept, strict=True)
        self._kept = []
        data = [d if isinstance(d, bytes) else serialize(d) for d in kept]
        msg = self._batch_type()
        self._seq += 1
        msg.source = self.source
        msg.seq = self._seq
        msg.cpu_ns = self.cpu_ns  # the flushes before this one (this one's in the next batch)
        msg.topics = list(topics)
        msg.log_times = array("q", times)
        msg.sequences = array("I", sequences)
        msg.sizes = array("I", map(len, data))
        msg.data = array("B", b"".join(data))
        self._pub.publish(msg)
        self._sent = True

    def close(self) -> None:
        """The last batch (the process's nodes are being destroyed), and up to
        :data:`CLOSE_WAIT` for the recorders to acknowledge what was sent: a batch still unread
        when its writer's process ends was seen lost (the last 9 of 300 messages in test_tap;
        and, with nothing left to send at the stop, the last 24, sent by the round just
        before it, when only a last batch was waited for)."""
        if self._node is not None and self._node.context.ok():
            pub = self._pub
            if self._kept:
                self.flush()
            if pub is not None and self._sent:
                pub.wait_for_all_acked(Duration(seconds=CLOSE_WAIT))
        self._pub = None
        self._node = None
