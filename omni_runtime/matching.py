"""Matched endpoints: each process says what its endpoints are matched with, so a lockstep match
starts only when no process would miss another's first messages.

Why: the simulator used to start a lockstep match once its own publishers and subscriptions were
connected and the graph, as its own participant saw it, had not changed for ``start_settle``
seconds. That says nothing about the pairs it is not part of. Seen in three runs of the same
3 s match (seed 1): once, cyan's world model had not yet matched the robots' local worlds, so its
first team world model came at 0.47 s with three robots instead of at 0.0 s with four; the AI
Core's first role assignment differed; the recorder, not yet matched either, lost that team's
first 18 role assignments. A volatile reader matched late never gets what was published before.

How:

- Every process run by :func:`omni_runtime.process.run_nodes` has a :class:`MatchReporter`, attached
  to its first node. Every :data:`PERIOD` (wall time) it counts, for every publisher and
  subscription of the process's nodes, the peers it is matched with (the process's own, delivered
  intra-process, included: :mod:`omni_runtime.intra`), and latches an ``omni_msgs/EndpointMatches``
  on :data:`TOPIC` when that changed. While the count stays the same the next one comes twice as
  late, up to :data:`MAX_PERIOD`; a change, a node made or a node's pending flag set brings it back
  to :data:`PERIOD` (the timer's own period changes: a process does not wake for it meanwhile). A
  count walks every endpoint (about 40 in a robot's process, each a call into Fast DDS: 0.7 ms a
  count), so counting every :data:`PERIOD` all match long cost 0.7 % of the match's CPU; the graph
  settles before the start, and what matters after it (a peer going or coming) is still reported.
  Nodes still being made, and nodes that say they have not settled
  (:meth:`MatchReporter.set_pending`: a recorder still deciding how to take a topic), are listed as
  pending.
- The simulator (:class:`sim_bridge.bridge.BridgeNode`) keeps the newest report of every
  process and, besides its own checks, starts only when :func:`unmatched` finds nothing: every
  endpoint matched with as many peers as its own (settled) view of the graph shows on that
  topic, and nothing pending. A process outside the stack (a plain rclpy tool) sends no report
  and is not waited for; its endpoints still count as peers of the stack's.

An endpoint that can never match all it sees (a QoS incompatible with a peer's) keeps the start
waiting until the simulator's ``start_timeout``, which then names it.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterable
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from omni_runtime import qos
from omni_runtime.per_context import PerContext

__all__ = ["MAX_PERIOD", "PERIOD", "TOPIC", "MatchReporter", "enable", "for_context", "unmatched"]

TOPIC = "/_graph/matches"
PERIOD = 0.5
"""Wall seconds between two counts of a process's matches while they change."""
MAX_PERIOD = 8.0
"""Wall seconds at most between two counts of matches that stay the same."""
_reporters: PerContext[MatchReporter] = PerContext(lambda: MatchReporter())
enable = _reporters.enable
for_context = _reporters.get


class MatchReporter:
    """One process's report of its endpoints' matches (module docstring)."""

    def __init__(self) -> None:
        self.source = f"{socket.gethostname()}/{os.getpid()}"
        self.nodes: list[Node] = []
        self.pending: set[str] = set()
        self._settling: set[str] = set()
        self._pub: Any = None
        self._last: Any = None  # the last report sent
        self._interval = PERIOD  # wall seconds from this count to the next
        self._timer: Any = None
        self._type: Any = None

    def attach(self, node: Node) -> None:
        """Publish from ``node`` (the process's first)."""
        if self._pub is not None:
            return
        from omni_msgs.msg import EndpointMatches

        self._type = EndpointMatches
        # rclpy's own create_publisher: neither tapped nor intra-process
        self._pub = Node.create_publisher(node, EndpointMatches, TOPIC, qos.LATCHED)
        self._timer = node.create_timer(PERIOD, self.update,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def node_started(self, name: str) -> None:
        self.pending.add(name)

    def node_made(self, node: Node) -> None:
        self.pending.discard(node.get_fully_qualified_name())
        self.nodes.append(node)
        self.update()

    def set_pending(self, name: str, pending: bool) -> None:
        """Node ``name`` has (not) settled; reported at the next count, within :data:`PERIOD`.
        The same flag again changes nothing (a recorder says it at every look for topics, every
        0.5 s: restarting the timer each time would hold its counts off for good)."""
        if (name in self._settling) == pending:
            return
        self._set_interval(PERIOD)
        if self._timer is not None:
            self._timer.reset()
        if pending:
            self._settling.add(name)
        else:
            self._settling.discard(name)

    def entries(self) -> list[tuple[str, bool, int]]:
        """(topic, is a publisher, matched peers) of every endpoint of the made nodes, sorted;
        the reports' own topic left out (who reads them is no one's business)."""
        out = []
        for node in self.nodes:
            for pub in node.publishers:
                if pub.topic_name != TOPIC:
                    out.append((pub.topic_name, True, pub.get_subscription_count()))
            for sub in node.subscriptions:
                if sub.topic_name != TOPIC:
                    out.append((sub.topic_name, False, sub.get_publisher_count()))
        return sorted(out)

    def report(self) -> Any:
        """The process's report as it stands (a process does not hear its own on DDS: Fast DDS
        ignores its local endpoints where intra-process delivery is on)."""
        entries = self.entries()
        msg = self._type()
        msg.source = self.source
        msg.nodes = [n.get_fully_qualified_name() for n in self.nodes]
        msg.pending = sorted(self.pending | self._settling)
        msg.topics = [t for t, _, _ in entries]
        msg.publisher = [p for _, p, _ in entries]
        msg.matched = [m for _, _, m in entries]
        return msg

    def _set_interval(self, seconds: float) -> None:
        """The timer's period (rcl takes a new period from the call after the next)."""
        if seconds != self._interval:
            self._interval = seconds
            if self._timer is not None:
                self._timer.timer_period_ns = int(seconds * 1e9)

    def update(self) -> None:
        """Count the matches now; latch a report if they or the nodes changed. The next count
        comes :data:`PERIOD` later after a change, twice the last interval (up to
        :data:`MAX_PERIOD`) after none (module docstring)."""
        if self._pub is None:
            return
        try:
            msg = self.report()
        except Exception:  # an endpoint destroyed under the count (a node going away)
            return
        same = msg == self._last
        self._set_interval(min(2.0 * self._interval, MAX_PERIOD) if same else PERIOD)
        if same:
            return
        self._last = msg
        self._pub.publish(msg)

    def close(self) -> None:
        self.nodes.clear()
        self._pub = None


def unmatched(reports: Iterable[Any], peers: Callable[[str, bool], int],
              live: Callable[[str], bool]) -> list[str]:
    """What keeps the graph from being matched, as lines to log (empty: all matched).

    ``reports``: the newest ``EndpointMatches`` of each process; ``peers(topic, publisher)``:
    how many endpoints of the other kind the caller's own view of the graph shows on ``topic``
    (subscriptions for a publisher); ``live(node)``: whether the node is in that view (a report
    none of whose nodes is, is of a process that has gone, and is ignored).
    """
    out: list[str] = []
    for r in reports:
        names = [str(n) for n in (*r.nodes, *r.pending)]
        if names and not any(live(n) for n in names):
            continue
        out.extend(f"{r.source}: {n} not settled" for n in r.pending)
        if not (len(r.topics) == len(r.publisher) == len(r.matched)):
            out.append(f"{r.source}: a malformed report ({len(r.topics)} topics, "
                       f"{len(r.publisher)} kinds, {len(r.matched)} counts)")
            continue
        for topic, publisher, matched in zip(r.topics, r.publisher, r.matched, strict=True):
            want = peers(topic, bool(publisher))
            if matched != want:
                kind, other = ("publisher", "subscriptions") if publisher else \
                    ("subscription", "publishers")
                out.append(f"{r.source}: {kind} of {topic} matched with {matched} of the "
                           f"{want} {other} in the graph")
    return out
