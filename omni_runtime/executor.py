"""A lean single-threaded executor: one wait set, rebuilt only when the entities change.

rclpy's stock ``SingleThreadedExecutor`` gathers every node's entities, builds a new
``rcl_wait_set`` and wraps each ready callback in a ``Task`` on *every* callback; with parameter
services on every node that costs more than the lockstep message chain itself (ENVIRONMENT.md:
about half the throughput). This executor keeps one ``WaitSet`` sized for all entities of its
nodes, refills it each round (adding a handle is a cheap C call), waits once, and calls every ready
callback directly. It still serves subscriptions, timers (on ROS/sim time: rcl wakes them on
clock jumps), service and client handles (the parameter services among them), guard conditions,
waitables (QoS event handlers) and tasks/coroutines created with ``create_task`` or returned by
``async`` callbacks.

QoS event handlers (rclpy gives every publisher and subscription two, for incompatible QoS and
incompatible types: about 80 in one robot's process) are looked at every ``_EVENT_PERIOD`` wall
seconds instead of every round: they only report misconfigurations, and adding and checking them
in Python each round cost more than a whole lockstep hop. Their events stay set until taken, so
none is lost; it is served up to ``_EVENT_PERIOD`` (plus one wait) later.

Service handles (rclpy gives every node six parameter services: 42 in a playing robot's
process, against its 16 subscriptions and 7 timers) are added to the wait set every
``_SERVICE_PERIOD`` wall seconds too: a round at least that long after the last one with them
adds them. A round without them never waits past one period after they fell due, so a request
is answered within about two periods even in a process nothing else wakes (in a round with them
a request ends the wait at once). A busy process's rounds come far more often than that, and its
waits never time out for the services: the first version bounded every wait by the time they
fell due, which in a 4v4 match ended a robot's wait with nothing to do ten times a wall second.
Adding them every round was most of what filling the wait set cost (51-69 us a round in a
robot's process, this machine), and a robot's process runs some 150 rounds per sim second. A
request stays queued in its service until taken: none is lost.

A *polled* subscription (``OmniNode.create_subscription(..., polled=True)``: a robot's role engine
reading the team world model) is taken in every round but added to the wait set only in a round
that follows ``_POLL_QUIET`` wall seconds without one or a wait that timed out, and a wait is never
longer than that while it is left out: a message on it rides on the rounds the process runs anyway
(a robot's 100 Hz encoders) instead of waking the process on its own, and in a quiet process it
waits at most ``_POLL_QUIET``. Its messages are taken after the round's own, intra-process
deliveries included, so they never hold up a control chain. Measured in an unrecorded 4v4 match:
the team world model alone woke each robot's process 28 times per sim second, a wake-up costing a
round (250-370 us of CPU there).

The callbacks of one round run in the order their nodes were added (and within a node, their
entities were made): rclpy's executors keep their nodes in a set, so two processes of the same
stack took the same round's messages in different orders. A robot's stack relies on the order:
its vision, added first, takes a camera tick's image before odometry takes the encoders of the
same tick (``omni_bringup.stack.robot_stack``).

Callback groups are not consulted: every callback runs in the spinning thread, one at a time, which
is what a mutually exclusive group guarantees anyway.
"""

from __future__ import annotations

import inspect
import threading
import time
from collections.abc import Callable, Coroutine
from typing import Any

from rclpy.client import Client
from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.task import Future, Task
from rclpy.timer import Timer
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import Waitable

from omni_runtime import intra, tap

__all__ = ["LeanExecutor"]

# Messages taken from one subscription per round before moving on (keeps rounds fair).
_MAX_TAKE = 16
# Wall seconds between two rounds that include the QoS event handlers (module docstring).
_EVENT_PERIOD = 0.25
# Wall seconds between two rounds that include the service handles (module docstring).
_SERVICE_PERIOD = 0.1
# Wall seconds without a round after which polled subscriptions join the wait set again.
_POLL_QUIET = 0.05


class LeanExecutor(Executor):
    """Single-threaded executor with a cached wait set (see module docstring)."""

    def __init__(self, *, context: Any = None) -> None:
        super().__init__(context=context)
        #: messages taken from one subscription per round; a batching process (the recorder,
        #: a round every 50 ms) raises it, or a fast stream outruns the rounds
        self.max_take = _MAX_TAKE
        self._dirty = True
        self._order: dict[Any, None] = {}  # the nodes in the order they were added
        self._wait_set: Any = None
        self._subs: list[Subscription] = []
        self._polled: list[Subscription] = []
        self._polled_set: set[Subscription] = set()  # the same, looked up per ready one
        self._polled_handles: list[Any] = []
        self._last_round = 0.0  # time.monotonic() at the end of the last woken round
        self._polls_waited = False  # this round's wait set has the polled subscriptions
        self._timers: list[Timer] = []
        self._clients: list[Client] = []
        self._services: list[Service] = []
        self._guards: list[GuardCondition] = []
        self._waitables: list[Waitable] = []
        self._events: list[EventHandler] = []
        self._events_due = 0.0  # time.monotonic() of the next round with the event handlers
        self._services_due = 0.0  # time.monotonic() of the next round with the services
        self._context_up = False  # the context was up after this round's wait
        self._ready_waitables: list[Waitable] = []  # those added to this round's wait set
        self._sub_by_ptr: dict[int, Subscription] = {}
        self._timer_by_ptr: dict[int, Timer] = {}
        self._client_by_ptr: dict[int, Client] = {}
        self._service_by_ptr: dict[int, Service] = {}
        self._guard_by_ptr: dict[int, GuardCondition] = {}
        self._own_guards: set[int] = set()
        self._handles: tuple[list[Any], ...] = ([], [], [], [], [])
        # intra-process delivery (omni_runtime.intra), where the context has it: messages
        # published in the process are run at the end of the round that published them; a
        # guard condition wakes the wait when one is published from another thread
        self._intra = intra.for_context(self._context)
        self._tap = tap.for_context(self._context)  # sends its batches after rounds
        self._intra_guard: GuardCondition | None = None
        if self._intra is not None:
            self._intra_guard = GuardCondition(None, None, context=self._context)
            self._intra.wake = self._intra_guard.trigger

    def add_node(self, node: Any) -> bool:
        self._dirty = True
        added = super().add_node(node)
        if added:
            self._order[node] = None
        return added

    def remove_node(self, node: Any) -> None:
        self._dirty = True
        super().remove_node(node)
        self._order.pop(node, None)

    # -- building -------------------------------------------------------------------------
    def _rebuild(self) -> None:
        # in the order they were added; rclpy's shutdown empties its set without remove_node
        present = set(self.get_nodes())
        nodes = [n for n in self._order if n in present]
        self._subs = [s for n in nodes for s in n.subscriptions]
        self._timers = [t for n in nodes for t in n.timers]
        self._clients = [c for n in nodes for c in n.clients]
        self._services = [s for n in nodes for s in n.services]
        self._guards = [g for n in nodes for g in n.guards]
        waitables = [w for n in nodes for w in n.waitables]
        self._events = [w for w in waitables if isinstance(w, EventHandler)]
        self._waitables = [w for w in waitables if not isinstance(w, EventHandler)]
        own = [g for g in (self._guard, self._sigint_gc) if g is not None]
        woken = [self._intra_guard] if self._intra_guard is not None else []
        counts = [len(self._subs), len(self._guards) + len(own) + len(woken), len(self._timers),
                  len(self._clients), len(self._services), 0]
        for waitable in (*self._waitables, *self._events):
            n = waitable.get_num_entities()
            counts[0] += n.num_subscriptions
            counts[1] += n.num_guard_conditions
            counts[2] += n.num_timers
            counts[3] += n.num_clients
            counts[4] += n.num_services
            counts[5] += n.num_events
        self._wait_set = _rclpy.WaitSet(*counts, self._context.handle)
        self._sub_by_ptr = {s.handle.pointer: s for s in self._subs}
        self._timer_by_ptr = {t.handle.pointer: t for t in self._timers}
        self._client_by_ptr = {c.handle.pointer: c for c in self._clients}
        self._service_by_ptr = {s.handle.pointer: s for s in self._services}
        self._guard_by_ptr = {g.handle.pointer: g for g in self._guards}
        self._own_guards = {g.handle.pointer for g in own}
        self._polled = [s for s in self._subs if getattr(s, "polled", False)]
        self._polled_set = set(self._polled)
        self._polled_handles = [s.handle for s in self._polled]
        # the C handles, looked up once: a property call per entity and round cost more than
        # adding it to the wait set
        self._handles = ([s.handle for s in self._subs if s not in self._polled_set],
                         [c.handle for c in self._clients],
                         [v.handle for v in self._services], [t.handle for t in self._timers],
                         [g.handle for g in (*self._guards, *own, *woken)])
        self._dirty = False

    def _fill(self) -> None:
        ws = self._wait_set
        ws.clear_entities()
        subs, clients, services, timers, guards = self._handles
        for add, handles in ((ws.add_subscription, subs), (ws.add_client, clients),
                             (ws.add_timer, timers), (ws.add_guard_condition, guards)):
            for h in handles:
                add(h)
        now = time.monotonic()
        self._polls_waited = bool(self._polled) and now - self._last_round >= _POLL_QUIET
        if self._polls_waited:
            for h in self._polled_handles:
                ws.add_subscription(h)
        if services and now >= self._services_due:
            self._services_due = now + _SERVICE_PERIOD
            for h in services:
                ws.add_service(h)
        waitables = self._waitables
        if self._events and now >= self._events_due:
            self._events_due = now + _EVENT_PERIOD
            waitables = [*waitables, *self._events]
        for w in waitables:
            w.add_to_wait_set(ws)
        self._ready_waitables = waitables

    # -- running --------------------------------------------------------------------------
    def _call(self, callback: Callable[..., Any], *args: Any) -> None:
        result = callback(*args)
        if inspect.iscoroutine(result):
            self._start_coroutine(result)

    def _start_coroutine(self, coro: Coroutine[Any, Any, Any]) -> None:
        task = Task(coro, executor=self)
        with self._tasks_lock:
            self._tasks.append((task, None, None))
        self._run_tasks()

    def _run_tasks(self) -> None:
        with self._tasks_lock:
            if not self._tasks:
                return
            tasks = list(self._tasks)
        for task, _entity, _node in tasks:
            if not task.done() and not task.executing():
                task()
                if task.done() and task.exception() is not None:
                    raise task.exception()
        with self._tasks_lock:
            self._tasks = [t for t in self._tasks if not t[0].done()]

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait once (up to ``timeout_sec``; forever if None) and run everything that is ready."""
        # the context was found up after the last wait, and only callbacks ran since: one
        # check a round (rclpy's Context.ok() takes a lock and the handle: 5.5 % of a robot
        # process's GIL time when it ran twice a round, py-spy in the 4v4 match)
        if self._is_shutdown or not (self._context_up or self._context.ok()):
            return
        self._context_up = False
        self._run_tasks()
        try:
            if self._dirty:
                self._rebuild()
            self._fill()
        except (InvalidHandle, _rclpy.RCLError):
            # An entity was destroyed between its guard trigger and this round, or without one
            # (rclpy's destroy_timer and destroy_subscription wake no executor).
            self._dirty = True
            return
        ws = self._wait_set
        local = self._intra
        if local is not None:
            local.spin_thread = threading.get_ident()
            if local.queue:
                timeout_sec = 0.0  # messages in flight: poll DDS, then run them
        if self._services:  # never wait past a period after the services fell due
            due = max(0.0, self._services_due + _SERVICE_PERIOD - time.monotonic())
            timeout_sec = due if timeout_sec is None or timeout_sec < 0 else min(timeout_sec, due)
        if self._polled and not self._polls_waited:  # nor, without them, past a quiet spell
            timeout_sec = _POLL_QUIET if timeout_sec is None or timeout_sec < 0 \
                else min(timeout_sec, _POLL_QUIET)
        try:
            ws.wait(timeout_sec_to_nsec(timeout_sec))
        except _rclpy.RCLError:
            if self._context.ok():
                raise
            raise ExternalShutdownException() from None  # shut down by a callback
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        self._context_up = True
        ready_subs = ws.get_ready_entities("subscription")
        guards = ws.get_ready_entities("guard_condition")
        timers = ws.get_ready_entities("timer")
        # a wait that ended with nothing ready (a timeout) does not count as a round for the
        # polled subscriptions: an idle process waits on them again from _POLL_QUIET after its
        # last woken round, it does not wake every _POLL_QUIET to look
        woken = bool(ready_subs or guards or timers)
        for ptr in guards:
            if ptr in self._own_guards:
                self._dirty = True  # nodes or entities changed, or a task was created
            else:
                guard = self._guard_by_ptr.get(ptr)
                if guard is not None and guard.callback is not None:
                    self._call(guard.callback)
        for ptr in timers:
            timer = self._timer_by_ptr.get(ptr)
            if timer is None:
                continue
            try:
                if not timer.handle.is_timer_ready():
                    continue
                timer.handle.call_timer()
            except InvalidHandle:
                self._dirty = True
                continue
            if timer.callback is not None:
                self._call(timer.callback)
        polled_ready = []
        for ptr in ready_subs:
            sub = self._sub_by_ptr.get(ptr)
            if sub is not None:
                if self._polls_waited and sub in self._polled_set:
                    polled_ready.append(sub)  # after the round's own messages, as below
                else:
                    self._take_all(sub)
        for ptr in ws.get_ready_entities("service"):
            srv = self._service_by_ptr.get(ptr)
            if srv is not None:
                self._serve(srv)
        for ptr in ws.get_ready_entities("client"):
            cli = self._client_by_ptr.get(ptr)
            if cli is not None:
                self._receive(cli)
        for waitable in self._ready_waitables:
            if waitable.is_ready(ws):
                data = waitable.take_data()
                for future in waitable._futures:
                    future._set_executor(self)
                self._start_coroutine(waitable.execute(data))
        if local is not None:
            local.drain(self._call)
        if self._polled:
            for sub in polled_ready if self._polls_waited else self._polled:
                self._take_all(sub)
            if local is not None:
                local.drain(self._call)
        if woken:
            self._last_round = time.monotonic()
            if self._tap is not None:
                self._tap.after_round()
        self._run_tasks()

    def _take_all(self, sub: Subscription) -> None:
        message_only = sub._callback_type is Subscription.CallbackType.MessageOnly
        for _ in range(self.max_take):
            try:
                info = sub.handle.take_message(sub.msg_type, sub.raw)
            except InvalidHandle:
                self._dirty = True
                return
            if info is None:
                return
            if message_only:
                self._call(sub.callback, info[0])
            else:
                self._call(sub.callback, *info)

    def _serve(self, srv: Any) -> None:
        try:
            request, header = srv.handle.service_take_request(srv.srv_type.Request)
        except InvalidHandle:
            self._dirty = True
            return
        if header is None:
            return
        response = srv.callback(request, srv.srv_type.Response())
        if inspect.iscoroutine(response):
            async def _respond(coro: Coroutine[Any, Any, Any] = response) -> None:
                srv.send_response(await coro, header)
            self._start_coroutine(_respond())
        else:
            srv.send_response(response, header)

    def _receive(self, cli: Any) -> None:
        try:
            header, response = cli.handle.take_response(cli.srv_type.Response)
        except InvalidHandle:
            self._dirty = True
            return
        if header is None:
            return
        try:
            future = cli.get_pending_request(header.request_id.sequence_number)
        except KeyError:
            return  # cancelled
        future._set_executor(self)
        future.set_result(response)

    def spin_once_until_future_complete(self, future: Future, timeout_sec: Any = None) -> None:
        future.add_done_callback(lambda _f: self.wake())
        timeout = getattr(timeout_sec, "timeout", timeout_sec)
        self.spin_once(timeout)
