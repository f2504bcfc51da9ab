"""Intra-process delivery: messages between nodes of one process skip DDS.

rclpy has no intra-process communication (rclcpp has): a message from one node of a process to
another is converted to C, serialized, handed through Fast DDS and converted back, about 100 us
a hop for a ``PoseWithCovarianceStamped`` on this machine, and each hop costs the executor a round.
In a robot's process the control chain (encoders -> odometry -> localization -> control, kicker,
role engine) is such hops. With intra-process delivery on, a message published in the process is
handed as the same Python object to every subscription of the process on that topic (in
publication order, by the :class:`~omni_runtime.executor.LeanExecutor` in its next round, so a
chain of callbacks runs in one round), and goes to DDS only when a reader in another process is
matched (or the topic is latched, so that a late joiner still gets it).

The process's DDS participant is created with Fast DDS's ``fastdds.ignore_local_endpoints``
property (:func:`omni_runtime.dds_profile.process_profile`), so DDS never delivers a message of
the process to itself as well: exactly one copy arrives, from either path. Messages from other
processes arrive through DDS as before. Publisher and subscription match counts include the
local peers, so code that waits for its peers (the simulator's lockstep start) sees the same
numbers as without.

Rules this puts on nodes (all of omni-soccer's keep them): never change a message after
publishing it, and never change a received one; both may be shared. It is on only in processes
run by :func:`omni_runtime.process.run_nodes` of more than one node with the lean executor; a
Fast DDS profile of the user's (``FASTRTPS_DEFAULT_PROFILES_FILE``, the team hosts'
loopback-only one, say) is kept, with the property added to its default participant. A node
of plain rclpy (not an :class:`~omni_runtime.node.OmniNode`) does not take part, so such a node
must not share a process with intra-process delivery on.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

from omni_runtime.cdr import serialize, writer
from omni_runtime.per_context import PerContext
from omni_runtime.tap import Tap

__all__ = ["IntraProcess", "IntraPublisher", "enable", "for_context", "has_readers"]

_registry: PerContext[IntraProcess] = PerContext(lambda: IntraProcess())


def enable(context: Any) -> IntraProcess:
    """Turn intra-process delivery on for the nodes created in ``context`` from now on. The
    caller has set :func:`~omni_runtime.dds_profile.process_profile`'s file as the Fast DDS
    default profile before the context's participant exists (``rclpy.init``), or every local
    message would arrive twice."""
    return _registry.enable(context)


def for_context(context: Any) -> IntraProcess | None:
    """The intra-process bus of ``context``, or None when it is off there."""
    return _registry.get(context)


def has_readers(pub: Any) -> bool:
    """Whether a message ``pub`` (any rclpy publisher) published now would reach anyone: a
    subscription here or elsewhere, or a recorder through the process's tap."""
    tap = getattr(pub, "tap", None)
    return (tap is not None and pub.topic_name in tap.wanted) or pub.get_subscription_count() > 0


def _compatible(pub: QoSProfile, sub: QoSProfile) -> bool:
    """Whether DDS would match these QoS (request-offered: a reliable reader needs a reliable
    writer, a transient-local reader a transient-local writer)."""
    if (sub.reliability == ReliabilityPolicy.RELIABLE
            and pub.reliability == ReliabilityPolicy.BEST_EFFORT):
        return False
    return not (sub.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and pub.durability == DurabilityPolicy.VOLATILE)


class _LocalSub:
    """A subscription as the bus sees it."""

    __slots__ = ("alive", "callback", "msg_type", "qos", "raw", "sub", "with_info")

    def __init__(self, sub: Subscription) -> None:
        self.sub = sub
        self.callback = sub.callback
        self.msg_type = sub.msg_type
        self.qos = sub.qos_profile
        # bytes for a raw subscription, unless it takes the message from this process
        self.raw = sub.raw and not getattr(sub, "local_messages", False)
        self.with_info = sub._callback_type is not Subscription.CallbackType.MessageOnly
        self.alive = True


class IntraProcess:
    """The local publishers and subscriptions of one context, and the messages in flight."""

    def __init__(self) -> None:
        self.subs: dict[str, list[_LocalSub]] = {}
        self.pubs: dict[str, list[IntraPublisher]] = {}
        self.queue: deque[tuple[_LocalSub, Any, int]] = deque()
        #: set by the executor: the thread that spins, and how to wake it from another
        self.spin_thread: int | None = None
        self.wake: Callable[[], None] | None = None

    # -- registration ---------------------------------------------------------------------
    def add_subscription(self, sub: Subscription) -> None:
        entry = _LocalSub(sub)
        self.subs.setdefault(sub.topic_name, []).append(entry)
        for pub in self.local_publishers(sub):
            pub.replay_latched(entry)

    def remove_subscription(self, sub: Subscription) -> None:
        entries = self.subs.get(sub.topic_name, [])
        for entry in entries:
            if entry.sub is sub:
                entry.alive = False
        self.subs[sub.topic_name] = [e for e in entries if e.alive]

    def add_publisher(self, pub: IntraPublisher) -> None:
        self.pubs.setdefault(pub.topic_name, []).append(pub)

    def remove_publisher(self, pub: IntraPublisher) -> None:
        self.pubs[pub.topic_name] = [p for p in self.pubs.get(pub.topic_name, []) if p is not pub]

    def local_subscriptions(self, pub: IntraPublisher) -> list[_LocalSub]:
        return [e for e in self.subs.get(pub.topic_name, ())
                if e.msg_type is pub.msg_type and _compatible(pub.qos_profile, e.qos)]

    def local_publishers(self, sub: Subscription) -> list[IntraPublisher]:
        return [p for p in self.pubs.get(sub.topic_name, ())
                if p.msg_type is sub.msg_type and _compatible(p.qos_profile, sub.qos_profile)]

    # -- delivery -------------------------------------------------------------------------
    def enqueue(self, entry: _LocalSub, msg: Any, sequence: int) -> None:
        self.queue.append((entry, msg, sequence))
        if self.wake is not None and threading.get_ident() != self.spin_thread:
            self.wake()  # published outside the spinning thread: it may be waiting

    def drain(self, call: Callable[..., None], limit: int = 1000) -> None:
        """Run the callbacks of the messages in flight, those they publish included, up to
        ``limit`` (the rest waits for the next round, so a publish loop cannot starve DDS).
        A round of a robot's chain runs some tens; a lockstep loop that closes within one
        process (the simulator and a control node together, as in the ``single`` grouping)
        never ends by itself, and with 100,000 it ran 20 s between two looks at DDS and at a
        stop request (seen: SIGTERM took 20 s)."""
        queue = self.queue
        for _ in range(limit):
            if not queue:
                return
            entry, msg, sequence = queue.popleft()
            if not entry.alive:
                continue
            if entry.raw:
                msg = serialize(msg)
            if entry.with_info:
                now = time.time_ns()
                call(entry.callback, msg, {
                    "source_timestamp": now, "received_timestamp": now,
                    "publication_sequence_number": sequence,
                    "reception_sequence_number": sequence})
            else:
                call(entry.callback, msg)


class IntraPublisher(Publisher):
    """A publisher that hands its messages to the subscriptions of its process directly and
    to DDS only for readers elsewhere (module docstring), and to the process's tap
    (:mod:`omni_runtime.tap`) while a recorder asks for its topic. Made by
    ``OmniNode.create_publisher`` where the process has either."""

    intra: IntraProcess | None = None  # set right after construction
    tap: Tap | None = None

    def attach(self, intra: IntraProcess | None, tap: Tap | None = None,
               node_name: str = "") -> None:
        self.intra = intra
        self._topic = self.topic_name
        self._sequence = 0
        self._latched = self.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        self._kept: deque[Any] = deque(maxlen=max(1, self.qos_profile.depth))
        self._written = writer(self.msg_type) is not None  # by omni_runtime.cdr
        if intra is not None:
            intra.add_publisher(self)
        if tap is not None and not self._latched:  # a recorder subscribes to latched topics
            self.tap = tap
            tap.add_endpoint(self, self._topic, node_name)

    def publish(self, msg: Any) -> None:
        """``msg``: a message of the publisher's type, or, where the process has no
        intra-process delivery, its CDR bytes (as rclpy's publishers take them)."""
        intra, tap = self.intra, self.tap
        if intra is None and tap is None:
            super().publish(msg)
            return
        raw = intra is None and isinstance(msg, bytes)
        if not raw and not isinstance(msg, self.msg_type):  # type: ignore[arg-type]
            raise TypeError(f"Expected {self.msg_type}, got {type(msg)}")
        self._sequence += 1
        out = msg
        # readers in other processes (always DDS where the process has no intra delivery)
        remote = intra is None or self._latched or super().get_subscription_count() > 0
        if tap is not None and self._topic not in tap.wanted:
            tap = None  # not recorded
        if remote and not raw and (tap is not None or self._written):
            # once, for DDS below and the tap alike (by omni_runtime.cdr's writer where it has
            # one, not by rclpy's publish)
            out = serialize(msg)
        if tap is not None:
            tap.keep(self._topic, out, self._sequence)  # a message: serialized at the flush
        if intra is None:
            super().publish(out)
            return
        if self._latched:
            self._kept.append((msg, self._sequence))
            super().publish(out)
        elif remote:
            super().publish(out)
        for entry in intra.local_subscriptions(self):
            intra.enqueue(entry, msg, self._sequence)

    def replay_latched(self, entry: _LocalSub) -> None:
        """A new matching local subscription gets what a late DDS joiner would: the kept
        history, if it asks for it."""
        if (self._latched and entry.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and self.intra is not None):
            for msg, sequence in self._kept:
                self.intra.enqueue(entry, msg, sequence)

    def get_subscription_count(self) -> int:
        local = len(self.intra.local_subscriptions(self)) if self.intra is not None else 0
        return super().get_subscription_count() + local

    def destroy(self) -> None:
        if self.intra is not None:
            self.intra.remove_publisher(self)
            self.intra = None
        if self.tap is not None:
            self.tap.remove_endpoint(self)
            self.tap = None
        super().destroy()


class IntraSubscription(Subscription):
    """rclpy's Subscription whose publisher count includes the local publishers. rclpy builds
    subscriptions itself (there is no ``subscription_class`` as for publishers), so
    ``OmniNode.create_subscription`` re-classes the one it gets and sets :attr:`intra`."""

    intra: IntraProcess | None = None

    def get_publisher_count(self) -> int:
        local = len(self.intra.local_publishers(self)) if self.intra is not None else 0
        return super().get_publisher_count() + local

    def destroy(self) -> None:
        if self.intra is not None:
            self.intra.remove_subscription(self)
            self.intra = None
        super().destroy()
