"""The base of every omni-soccer node: typed parameters, rejection counters, time helpers.

A node class lists its parameters in ``PARAMS`` and gets them, validated, in ``self.params``;
bad input it refuses goes through :meth:`OmniNode.reject`, which counts it per reason, logs it
(throttled) and reports the counts on ``/diagnostics`` once a second (wall time, so a stalled sim
clock does not hide them).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any, ClassVar

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.utilities import get_default_context

from omni_runtime import intra, matching, qos, tap
from omni_runtime.fast_init import speed_up
from omni_runtime.params import Param, declare_params

__all__ = ["OmniNode", "StampOrder", "all_finite", "sec_to_stamp", "stamp_to_sec"]


def all_finite(values: Sequence[float]) -> bool:
    """True when every value is a finite number."""
    try:
        return all(math.isfinite(v) for v in values)
    except TypeError:
        return False


def stamp_to_sec(stamp: TimeMsg) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> TimeMsg:
    sec = math.floor(t)
    nanosec = round((t - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return TimeMsg(sec=int(sec), nanosec=int(nanosec))


class StampOrder:
    """The stamps of one input stream, which must increase.

    :meth:`check` says ``"next"`` for a newer stamp, ``"stale"`` for one not newer than the
    last (a duplicate, out of order: refuse it), and ``"jumped"`` for one more than ``jump``
    seconds older than the last: time jumped back (a restarted simulator, a replay started
    over, or the first genuine stamp after a bogus far-future one). The stream then restarts
    from that stamp and the caller resets what it integrated; without this, one far-future
    stamp would lock a node out of its input for good.
    """

    def __init__(self, jump: float = 1.0) -> None:
        self.jump = jump
        self.last: float | None = None

    def classify(self, t: float) -> str:
        """What ``t`` would be, without taking it."""
        last = self.last
        if last is None or t > last:
            return "next"
        return "stale" if last - t <= self.jump else "jumped"

    def check(self, t: float) -> str:
        """Classify ``t`` and, unless it is stale, take it as the newest stamp."""
        kind = self.classify(t)
        if kind != "stale":
            self.last = t
        return kind


class OmniNode(Node):
    """rclpy Node with declared, validated parameters and counted rejections."""

    #: Parameters of the node; subclasses extend this tuple.
    PARAMS: ClassVar[tuple[Param, ...]] = ()
    #: Whether the node's publishers serve the process's tap (the recorder's is not).
    TAPPED: ClassVar[bool] = True
    #: Wall seconds between two logged rejections (:meth:`reject`; every one is counted).
    REJECT_LOG_PERIOD: ClassVar[float] = 2.0

    def __init__(
        self,
        name: str,
        *,
        namespace: str = "",
        context: Context | None = None,
        cli_args: list[str] | None = None,
        parameter_overrides: dict[str, Any] | None = None,
    ) -> None:
        from rclpy.parameter import Parameter

        overrides = [Parameter(k, value=v) for k, v in (parameter_overrides or {}).items()]
        # before rclpy's __init__, which already creates entities (the /clock subscription of
        # use_sim_time among them) through the two methods below
        ctx = context if context is not None else get_default_context()
        self._intra = intra.for_context(ctx)
        self._tap = tap.for_context(ctx) if self.TAPPED else None
        matches = matching.for_context(ctx)
        super().__init__(
            name,
            namespace=namespace,
            context=context,
            cli_args=cli_args,
            parameter_overrides=overrides or None,
        )
        if self._tap is not None:
            self._tap.attach(self)
            self._tap.node_started(self.get_fully_qualified_name())
        if matches is not None:
            matches.attach(self)
            matches.node_started(self.get_fully_qualified_name())
        self.params: dict[str, Any] = declare_params(self, self.PARAMS, self.on_parameters_changed)
        self.rejections: Counter[str] = Counter()
        self._reject_logged = -math.inf  # time.monotonic() of the last rejection logged
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", qos.STATE)
        self._diag_timer = self.create_timer(
            1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def create_publisher(self, *args: Any, **kwargs: Any) -> Any:
        """rclpy's, with intra-process delivery where the process has it (:mod:`intra`), the
        process's tap for a recorder (:mod:`~omni_runtime.tap`), and the type's fast
        constructor (:mod:`~omni_runtime.fast_init`)."""
        speed_up(args[0] if args else kwargs.get("msg_type"))
        if self._intra is None and self._tap is None:
            return super().create_publisher(*args, **kwargs)
        pub = super().create_publisher(*args, publisher_class=intra.IntraPublisher, **kwargs)
        assert isinstance(pub, intra.IntraPublisher)
        pub.attach(self._intra, self._tap, self.get_fully_qualified_name())
        return pub

    def create_subscription(self, *args: Any, local_messages: bool = False, polled: bool = False,
                            **kwargs: Any) -> Any:
        """rclpy's, with intra-process delivery where the process has it (:mod:`intra`), and
        the type's fast constructor (:mod:`~omni_runtime.fast_init`): rclpy builds every
        message it takes with it. ``local_messages`` with ``raw=True``: the callback gets the
        CDR bytes from DDS but the message itself from a publisher in this process (it takes
        either: :mod:`omni_runtime.cdr`'s readers do), not bytes serialized for it. ``polled``:
        taken in the rounds the process runs anyway rather than waking it (for a low-rate
        stream that can wait a round: :mod:`omni_runtime.executor`)."""
        speed_up(args[0] if args else kwargs.get("msg_type"))
        sub = super().create_subscription(*args, **kwargs)
        sub.local_messages = local_messages  # type: ignore[attr-defined]  # read by intra
        sub.polled = polled  # type: ignore[attr-defined]  # read by the LeanExecutor
        if self._intra is not None:
            sub.__class__ = intra.IntraSubscription
            sub.intra = self._intra  # type: ignore[attr-defined]
            self._intra.add_subscription(sub)
        return sub

    def on_parameters_changed(self, names: list[str]) -> None:
        """Called after a run-time change of ``names`` was accepted; nodes override it."""

    def reject(self, reason: str) -> None:
        """Count and log a refused input (a NaN, an out-of-range value, a stale stamp ...):
        every one counted (``/diagnostics`` gives the counts), at most one logged per
        ``REJECT_LOG_PERIOD`` wall seconds.

        The throttle is kept here, not given to rclpy's logger (``throttle_duration_sec``): that
        logger finds its caller's file and line with ``inspect`` before it looks at the throttle,
        some 0.1 ms a call, and a localization that refuses sightings refuses several a frame
        (2.5 % of such a robot process's CPU, cProfile in a 4v4 match)."""
        self.rejections[reason] += 1
        now = time.monotonic()
        if now - self._reject_logged >= self.REJECT_LOG_PERIOD:
            self._reject_logged = now
            self.get_logger().warning(f"rejected input: {reason}")

    def diagnostic_values(self) -> dict[str, str]:
        """Extra key/values for /diagnostics; nodes override to add their own figures."""
        return {}

    def publish_diagnostics(self) -> None:
        """This node's DiagnosticStatus on ``/diagnostics`` (its timer's, once a wall second),
        built only if someone reads it: a subscription, or a recorder through the tap (in an
        unrecorded match nobody does, and each robot process's six nodes built theirs for
        nothing)."""
        if intra.has_readers(self._diag_pub):
            self._diag_pub.publish(self.diagnostics_message())

    def diagnostics_message(self) -> DiagnosticArray:
        """This node's ``/diagnostics`` message: its rejections and :meth:`diagnostic_values`,
        stamped now."""
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if self.rejections else DiagnosticStatus.OK,
            name=self.get_fully_qualified_name(),
            hardware_id=self.get_namespace(),
            message=f"{sum(self.rejections.values())} inputs rejected",
        )
        values = {f"rejected: {k}": str(v) for k, v in sorted(self.rejections.items())}
        values.update(self.diagnostic_values())
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        return msg
