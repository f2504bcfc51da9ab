"""``omni-replay``: look into a recording, play it back onto live topics, or re-run nodes on it.

    omni-replay info FILE
    omni-replay play FILE [--rate 2] [--start 10] [--stop 20] [--topics /a /b] [--loop]
    omni-replay rerun FILE --nodes localization,world_model [--set localization.fusion=eq41]
                           [--out FILE.rerun.mcap] [--tolerance 1e-9] [--json]
    omni-replay diff A.mcap B.mcap [--topics /a /b] [--tolerance 1e-9] [--json]

``info`` prints topics, types, counts, duration, start and end, compression and size, like
``ros2 bag info``, from the summary section (fast on any size); a file without one (a killed
recorder, a cut file) is scanned, with a warning on stderr. A file that cannot be read is a one-line
error and exit code 1.

``play`` publishes the recorded CDR bytes as they were recorded, at their original spacing in log
time (scaled by ``--rate``), from ``--start`` to ``--stop`` seconds after the recording's first
message, on ``--topics`` (default all), over and over with ``--loop``. Each topic gets the QoS its
publishers offered (reliability and durability of ``offered_qos_profiles``; a latched topic is
published transient local, and the last latched value before ``--start`` goes out first). The
recorded ``/clock`` is the recorded timeline and is played like any topic; a recording without one
gets a ``/clock`` from the log time (``--clock-rate`` Hz), so sim-time nodes follow either way.

``rerun`` runs the chosen nodes (names of :mod:`omni_bringup.registry`) live, on sim time, on the
recorded inputs, in lockstep: the recorded messages of every topic a chosen node subscribes to
(and no chosen node publishes) are published one at a time in log time order, and the next goes
out only once every chosen node's subscription on that topic has processed it and everything it
caused (messages between chosen nodes, timers the clock woke) has run. The nodes run with the
namespaces and parameters of the recording's ``omni_soccer`` metadata (``nodes``, see
:func:`omni_bringup.recorder.provenance`), or ``--namespace`` with defaults;
``--set NODE.PARAM=VALUE`` changes a parameter (what would this game have looked like with
another filter?). What they publish is written, with every recorded message, into a new MCAP
file under ``/rerun/<topic>``, and compared with what was recorded on the same topic: counts,
max and mean absolute difference of the numeric fields, first divergence. Exit code 0 when every
compared topic has the same count and no field differs by more than ``--tolerance``, 1
otherwise: a recorded game as a regression test.

``diff`` compares two recordings the same way, topic by topic (every topic either has, but
``/rosout``, ``/parameter_events`` and ``/diagnostics``; or ``--topics``): decoded messages paired
by header stamp, so padding bytes and log times do not count. It prints each topic's verdict and
the earliest first divergence over all topics (the sim time, the topic, the field), which is where
two runs of the same seed part; exit code 0 when every topic is the same, 1 otherwise.
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import os
import signal
import sys
import time
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import yaml

from omni_bringup import mcap_io

__all__ = ["TopicDiff", "compare", "main"]

_UNSEEN = ("/rosout", "/parameter_events", "/diagnostics")


# -- info -------------------------------------------------------------------------------------
def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n = n / 1024  # type: ignore[assignment]
    return f"{n} B"


def _when(ns: int) -> str:
    t = datetime.fromtimestamp(ns * 1e-9, tz=timezone.utc)
    return f"{t:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000 // 1_000_000:03d} UTC ({ns * 1e-9:.9f})"


def _qos_words(profiles: Sequence[Mapping[str, Any]]) -> str:
    if not profiles:
        return "-"
    p = profiles[0]
    more = f" (+{len(profiles) - 1} publishers)" if len(profiles) > 1 else ""
    words = f"{p.get('reliability')}, {p.get('durability')}"
    # an offered profile as discovery reports it has no history (rmw: unknown, depth 0), as
    # in rosbag2's recordings; a profile that has one says it
    if p.get("history") not in (None, "unknown", "system_default"):
        words += f", {p.get('history')} {p.get('depth')}"
    return words + more


def format_info(info: mcap_io.Info) -> str:
    """The ``ros2 bag info`` style text of :func:`mcap_io.read_info`."""
    lines = [
        f"Files:             {info.path.name}",
        f"Bag size:          {_size(info.size)}",
        f"Storage id:        mcap (profile {info.profile or '-'}; written by {info.library})",
        f"Duration:          {info.duration_s:.3f} s",
    ]
    if info.message_count:
        lines += [f"Start:             {_when(info.start_ns)}",
                  f"End:               {_when(info.end_ns)}"]
    compression = ", ".join(f"{k}: {v}" for k, v in sorted(info.compression.items())) or "-"
    lines += [f"Messages:          {info.message_count}",
              f"Chunks:            {info.chunks} ({compression})",
              f"Complete:          {'yes (summary)' if info.complete else 'no (scanned)'}"]
    prov = info.metadata.get(mcap_io.METADATA_NAME, {})
    if prov:
        lines.append(f"Provenance:        git {prov.get('git_revision', '?')}, seed "
                     f"{prov.get('seed') or '-'}, started {prov.get('started_utc', '?')}")
    cost = info.metadata.get(mcap_io.COST_METADATA_NAME, {})
    if cost:
        got = {k: cost.get(k, "?") for k in ("recorder_process_cpu_s", "taps_cpu_s",
                                             "tap_sources", "wall_s")}
        lines.append("Recording cost:    recorder process {recorder_process_cpu_s} CPU s, taps "
                     "{taps_cpu_s} CPU s in {tap_sources} processes, over {wall_s} s of wall "
                     "time".format(**got))
    pauses = info.metadata.get(mcap_io.PAUSES_METADATA_NAME)
    if pauses:
        lines.append(f"Paused:            {pauses.get('pauses', '?')} times, "
                     f"{pauses.get('paused_s', '?')} s of wall time")
    width = max((len(t.topic) for t in info.topics), default=0)
    tw = max((len(t.type) for t in info.topics), default=0)
    lines.append(f"Topic information: {len(info.topics)} topics")
    for t in info.topics:
        lines.append(f"  Topic: {t.topic:<{width}} | Type: {t.type:<{tw}} | Count: "
                     f"{t.count:>8} | Serialization Format: cdr | QoS: {_qos_words(t.qos)}")
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> int:
    info = mcap_io.read_info(args.file)
    for w in info.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(format_info(info))
    return 0


# -- play -------------------------------------------------------------------------------------
def qos_from_offered(profiles: Sequence[Mapping[str, Any]], depth: int = 100) -> Any:
    """The QoS to publish a recorded topic with: reliable/latched as every recorded publisher
    offered it (rosbag2's rule), keep last ``depth`` (1 for a latched topic: its last value)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = not profiles or all(p.get("reliability") == "reliable" for p in profiles)
    latched = mcap_io.latched(profiles)
    kept = max([int(p.get("depth", 1) or 1) for p in profiles] or [1])
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=kept if latched else max(depth, kept),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class _Stop:
    """Set by SIGINT/SIGTERM."""

    def __init__(self) -> None:
        self.requested = False
        signal.signal(signal.SIGINT, self._set)
        signal.signal(signal.SIGTERM, self._set)

    def _set(self, _signum: int, _frame: Any) -> None:
        self.requested = True


def _context(domain_id: int | None) -> Any:
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    kwargs: dict[str, Any] = {}
    if domain_id is not None:
        kwargs["domain_id"] = domain_id
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    return context


def _play(args: argparse.Namespace) -> int:
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from omni_bringup.recorder import message_class
    from omni_runtime.node import sec_to_stamp

    info = mcap_io.read_info(args.file)
    for w in info.warnings:
        print(f"warning: {w}", file=sys.stderr)
    topics = [t for t in info.topics if not args.topics or t.topic in args.topics]
    unknown = sorted(set(args.topics or ()) - {t.topic for t in info.topics})
    if unknown:
        print(f"warning: not in the recording: {', '.join(unknown)}", file=sys.stderr)
    if not topics or not info.message_count:
        print("error: nothing to play", file=sys.stderr)
        return 1
    start_ns = info.start_ns + round(args.start * 1e9)
    stop_ns = None if args.stop is None else info.start_ns + round(args.stop * 1e9)
    stop = _Stop()
    context = _context(args.domain_id)
    node = Node("omni_replay", context=context)
    pubs = {}
    for t in topics:
        cls = message_class(t.type)
        if cls is None:
            print(f"warning: {t.topic}: type {t.type} is not installed here; not played",
                  file=sys.stderr)
            continue
        pubs[t.topic] = node.create_publisher(cls, t.topic, qos_from_offered(t.qos))
    latched = [t.topic for t in topics if mcap_io.latched(t.qos) and t.topic in pubs]
    clock_pub = None
    if "/clock" not in {t.topic for t in info.topics} and args.clock_rate > 0:
        clock_pub = node.create_publisher(Clock, "/clock", 10)
    played = 0
    try:
        # let discovery match the subscribers first: until each topic has one, or --delay
        end = time.monotonic() + args.delay
        while time.monotonic() < end and not stop.requested and not all(
                p.get_subscription_count() > 0 for p in pubs.values()):
            time.sleep(0.02)
        time.sleep(min(0.2, args.delay))
        while True:
            if args.start > 0 and latched:  # the state a late start would have missed
                last: dict[str, bytes] = {}
                for m in mcap_io.read_messages(args.file, latched, end_ns=start_ns):
                    last[m.topic] = m.data
                for topic, data in last.items():
                    pubs[topic].publish(data)
            t0 = time.monotonic()
            next_clock = 0.0
            warnings: list[str] = []
            for m in mcap_io.read_messages(args.file, list(pubs), start_ns, stop_ns, warnings):
                due = (m.log_time - start_ns) * 1e-9 / args.rate
                while not stop.requested:
                    now = time.monotonic() - t0
                    if clock_pub is not None and now >= next_clock:
                        # never ahead of the message about to be played: a late loop would
                        # otherwise put the clock past the recording's end (seen: 3 ms)
                        recorded = min(start_ns + round(now * args.rate * 1e9), m.log_time)
                        clock_pub.publish(Clock(clock=sec_to_stamp(recorded * 1e-9)))
                        next_clock = now + 1.0 / args.clock_rate
                    wait = due - now
                    if wait <= 0:
                        break
                    time.sleep(min(wait, 1.0 / args.clock_rate if clock_pub else wait, 0.05))
                if stop.requested:
                    break
                pubs[m.topic].publish(m.data)
                played += 1
            if stop.requested or not args.loop:
                break
        time.sleep(0.2)  # let the last samples leave
    finally:
        node.destroy_node()
        context.try_shutdown()
    print(f"played {played} messages on {len(pubs)} topics")
    return 0


# -- rerun: comparison ----------------------------------------------------------------------
@dataclass
class TopicDiff:
    """How a re-run topic compares with the recorded one."""

    topic: str
    recorded: int
    rerun: int
    compared: int = 0
    max_diff: float = 0.0
    max_field: str = ""  # the field path where max_diff is
    mean_diff: float = 0.0
    first_divergence: str = ""
    #: the pairing key of the first divergence (stamp, ns; or index; diff: None for a topic
    #: without a header, whose index is no time)
    first_key: int | None = None

    def same(self, tolerance: float) -> bool:
        return (self.recorded == self.rerun and not self.first_divergence
                and self.max_diff <= tolerance)


def _leaves(msg: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(field path, value) of every primitive field of a rosidl message, arrays expanded."""
    if hasattr(msg, "get_fields_and_field_types"):
        for name in msg.get_fields_and_field_types():
            yield from _leaves(getattr(msg, name), f"{prefix}.{name}" if prefix else name)
    elif isinstance(msg, (str, bytes)):
        yield prefix, msg
    elif hasattr(msg, "__len__") and hasattr(msg, "__getitem__"):
        yield f"{prefix}.len", len(msg)
        for i in range(len(msg)):
            yield from _leaves(msg[i], f"{prefix}[{i}]")
    else:
        yield prefix, msg


def _pairs(recorded: Sequence[tuple[int, Any]], rerun: Sequence[tuple[int, Any]]
           ) -> Iterator[tuple[int, Any, Any]]:
    """Recorded and re-run messages paired by stamp (the n-th of a stamp with the n-th of the
    same stamp), in recorded order; messages without a stamp pair by index."""
    by_stamp: dict[int, list[Any]] = {}
    for stamp, msg in rerun:
        by_stamp.setdefault(stamp, []).append(msg)
    for i, (stamp, msg) in enumerate(recorded):
        queue = by_stamp.get(stamp)
        if queue:
            yield i, msg, queue.pop(0)


def compare(topic: str, recorded: Sequence[tuple[int, Any]], rerun: Sequence[tuple[int, Any]],
            tolerance: float, labels: tuple[str, str] = ("recorded", "rerun")) -> TopicDiff:
    """Compare messages given as (pairing key, message): the header stamp, or the index;
    ``labels`` name the two sides in the first divergence's text."""
    diff = TopicDiff(topic, len(recorded), len(rerun))
    total = 0.0
    n = 0
    paired = 0
    for i, a, b in _pairs(recorded, rerun):
        paired += 1
        for (path, x), (_p, y) in zip(_leaves(a), _leaves(b), strict=False):
            if isinstance(x, (str, bytes)) or isinstance(y, (str, bytes)):
                d = 0.0 if x == y else math.inf
            else:
                fx, fy = float(x), float(y)
                d = 0.0 if fx == fy else abs(fx - fy)
                if math.isnan(d):
                    d = 0.0 if math.isnan(fx) and math.isnan(fy) else math.inf
            if math.isfinite(d):
                total += d
                n += 1
            if d > diff.max_diff:
                diff.max_diff, diff.max_field = d, path
            if d > tolerance and not diff.first_divergence:
                diff.first_divergence = (f"message {i}: {path} {labels[0]} {_shown(x)}, "
                                         f"{labels[1]} {_shown(y)}")
                diff.first_key = recorded[i][0]
    diff.compared = paired
    diff.mean_diff = total / n if n else 0.0
    if paired < max(len(recorded), len(rerun)):
        if not diff.first_divergence:
            diff.first_divergence = (f"{len(recorded) - paired} {labels[0]} and "
                                     f"{len(rerun) - paired} {labels[1]} messages have no "
                                     "counterpart with the same stamp")
        a, b = Counter(k for k, _ in recorded), Counter(k for k, _ in rerun)
        alone = min((a - b) + (b - a))  # the first key only one side has
        diff.first_key = alone if diff.first_key is None else min(diff.first_key, alone)
    return diff


def _shown(value: Any) -> str:
    """A field's value as text: a numpy scalar as the Python number it holds."""
    return repr(value.item() if hasattr(value, "item") else value)


def _print_diffs(diffs: Sequence[TopicDiff], tolerance: float,
                 labels: tuple[str, str] = ("recorded", "rerun")) -> None:
    """One line per compared topic: counts, differences, verdict, first divergence."""
    for d in diffs:
        verdict = "same" if d.same(tolerance) else "DIFFERS"
        where = f" ({d.max_field})" if d.max_field else ""
        print(f"  {d.topic}: {labels[0]} {d.recorded}, {labels[1]} {d.rerun}, compared "
              f"{d.compared}, max diff {d.max_diff:.3g}{where}, mean diff {d.mean_diff:.3g}: "
              f"{verdict}" + (f"; first divergence: {d.first_divergence}"
                              if d.first_divergence else ""))


# -- rerun: running ---------------------------------------------------------------------------
def _type_name(cls: type) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def _overrides(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--set NODE.PARAM=VALUE`` (VALUE in YAML) as node name -> {param: value}."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, eq, text = item.partition("=")
        node, dot, param = key.strip().partition(".")
        if not (eq and dot and node and param):
            raise ValueError(f"--set takes NODE.PARAM=VALUE (e.g. localization.fusion=eq41), "
                             f"not {item!r}")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ValueError(f"--set {item!r}: the value is not YAML ({err})") from None
        out.setdefault(node, {})[param] = value
    return out


def _node_specs(info: mcap_io.Info, names: Sequence[str], namespaces: Sequence[str],
                overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[Any]:
    from omni_bringup.registry import resolve
    from omni_runtime.process import NodeSpec

    prov = info.metadata.get(mcap_io.METADATA_NAME, {})
    try:
        recorded = json.loads(prov.get("nodes", "[]"))
    except ValueError:
        recorded = []
    specs = []
    for name in names:
        cls = resolve(name)
        found = [NodeSpec(n["cls"], n["name"], n.get("namespace", ""),
                          dict(n.get("parameters", {})))
                 for n in recorded if isinstance(n, dict) and n.get("cls") == cls]
        if not found:
            if not namespaces:
                raise ValueError(f"the recording names no {name} node (its omni_soccer metadata "
                                 "has no 'nodes' entry for it); give --namespace")
            found = [NodeSpec(cls, name, ns) for ns in namespaces]
        specs.extend(found)
    overrides = overrides or {}
    unknown = sorted(set(overrides) - {s.name for s in specs})
    if unknown:
        raise ValueError(f"--set names {', '.join(unknown)}, not a re-run node "
                         f"({', '.join(sorted({s.name for s in specs}))})")
    return [NodeSpec(s.cls, s.name, s.namespace, {**s.parameters, **overrides.get(s.name, {})},
                     group=s.group) for s in specs]


class _Rerun:
    """The chosen nodes in one context, their publishers and subscriptions instrumented."""

    def __init__(self, specs: Sequence[Any], context: Any, step_timeout: float) -> None:
        from rclpy.node import Node
        from rclpy.serialization import serialize_message

        from omni_runtime.executor import LeanExecutor
        from omni_runtime.process import load_class

        self.executor = LeanExecutor(context=context)
        self.names = [f"{s.namespace.rstrip('/')}/{s.name}" for s in specs]
        self.nodes = []
        for spec in specs:
            cls = load_class(spec.cls)
            params = {**spec.parameters, "use_sim_time": True}
            node = cls(spec.name, namespace=spec.namespace, context=context,
                       parameter_overrides=params)
            self.nodes.append(node)
            self.executor.add_node(node)
        self.feeder = Node("omni_rerun_feeder", context=context)
        self.executor.add_node(self.feeder)
        self.step_timeout = step_timeout
        self.log_time = 0
        self.published: dict[str, int] = {}  # topic -> messages published on it so far
        self.processed: dict[int, int] = {}  # id(subscription) -> callbacks run
        self.outputs: list[tuple[int, str, bytes]] = []  # (log time, topic, CDR)
        self.output_types: dict[str, tuple[str, Any]] = {}
        self.subs: list[Any] = []
        self.timeouts = 0
        for node in self.nodes:
            for pub in node.publishers:
                if pub.topic_name in _UNSEEN:
                    continue
                self.output_types[pub.topic_name] = (_type_name(pub.msg_type), pub.qos_profile)
                pub.publish = self._capture(pub, pub.publish, serialize_message)
            for sub in node.subscriptions:
                self.subs.append(sub)
                self.processed[id(sub)] = 0
                sub.callback = self._count(sub, sub.callback)

    def _capture(self, pub: Any, publish: Any, serialize: Any) -> Any:
        topic = pub.topic_name

        def wrapped(msg: Any) -> None:
            self.published[topic] = self.published.get(topic, 0) + 1
            self.outputs.append((self.log_time, topic,
                                 msg if isinstance(msg, bytes) else serialize(msg)))
            publish(msg)
        return wrapped

    def _count(self, sub: Any, callback: Any) -> Any:
        key = id(sub)

        def wrapped(*args: Any) -> Any:
            self.processed[key] += 1
            return callback(*args)
        return wrapped

    def inputs(self) -> set[str]:
        return {s.topic_name for s in self.subs} - set(self.output_types)

    def connect(self, info: mcap_io.Info, timeout: float = 20.0) -> dict[str, Any]:
        """A feeder publisher per recorded input topic, matched with every subscription."""
        from omni_bringup.recorder import message_class

        recorded = {t.topic: t for t in info.topics}
        pubs = {}
        for topic in sorted(self.inputs() & set(recorded)):
            t = recorded[topic]
            cls = message_class(t.type)
            if cls is not None:
                pubs[topic] = self.feeder.create_publisher(cls, topic,
                                                           qos_from_offered(t.qos, 1000))
        wanted = [s for s in self.subs if s.topic_name in pubs]
        end = time.monotonic() + timeout
        while time.monotonic() < end and not all(s.get_publisher_count() > 0 for s in wanted):
            self.executor.spin_once(timeout_sec=0.05)
        unmatched = [s for s in wanted if s.get_publisher_count() == 0]
        for s in unmatched:
            print(f"warning: {s.topic_name}: a subscription of the re-run nodes did not match "
                  "the recorded QoS; it gets no input", file=sys.stderr)
        self.subs = [s for s in self.subs if s not in unmatched]
        return pubs

    def _caught_up(self) -> bool:
        return all(self.processed[id(s)] >= self.published.get(s.topic_name, 0)
                   for s in self.subs)

    def settle(self) -> None:
        """Spin until every subscription processed what was published on its topic and a
        round without a ready callback passes."""
        end = time.monotonic() + self.step_timeout
        while True:
            before = (sum(self.processed.values()), sum(self.published.values()))
            self.executor.spin_once(timeout_sec=0.0 if self._caught_up() else 0.01)
            after = (sum(self.processed.values()), sum(self.published.values()))
            if self._caught_up() and before == after:
                return
            if time.monotonic() > end:
                self.timeouts += 1
                return

    def feed(self, pub: Any, topic: str, data: bytes, log_time: int) -> None:
        self.log_time = log_time
        self.published[topic] = self.published.get(topic, 0) + 1
        pub.publish(data)
        self.settle()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for node in [*self.nodes, self.feeder]:
            node.destroy_node()


def _stamp_key(cls: Any, msg: Any, index: int) -> int:
    header = getattr(msg, "header", None)
    if header is not None and hasattr(header, "stamp"):
        return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return index


def _rerun(args: argparse.Namespace) -> int:
    from rclpy.serialization import deserialize_message

    from omni_bringup.recorder import message_class, qos_to_dict

    info = mcap_io.read_info(args.file)
    for w in info.warnings:
        print(f"warning: {w}", file=sys.stderr)
    names = [n.strip() for n in args.nodes.split(",") if n.strip()]
    specs = _node_specs(info, names, args.namespace or [], _overrides(args.set or []))
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".rerun.mcap")
    context = _context(args.domain_id)
    stop = _Stop()
    t_start = time.monotonic()
    try:
        rerun = _Rerun(specs, context, args.step_timeout)
        try:
            pubs = rerun.connect(info)
            fed = 0
            warnings: list[str] = []
            for m in mcap_io.read_messages(args.file, list(pubs), warnings=warnings):
                if stop.requested:
                    break
                rerun.feed(pubs[m.topic], m.topic, m.data, m.log_time)
                fed += 1
            rerun.settle()
            for w in warnings[len(info.warnings):]:
                print(f"warning: {w}", file=sys.stderr)
        finally:
            rerun.close()
    finally:
        context.try_shutdown()
    wall = time.monotonic() - t_start
    _write_rerun(args.file, out, rerun, qos_to_dict)
    diffs = []
    recorded_topics = {t.topic: t for t in info.topics}
    for topic, (type_name, _qos) in sorted(rerun.output_types.items()):
        if topic not in recorded_topics:
            continue
        cls = message_class(type_name)
        rec = [deserialize_message(m.data, cls)
               for m in mcap_io.read_messages(args.file, [topic])]
        new = [deserialize_message(d, cls) for _t, tp, d in rerun.outputs if tp == topic]
        diffs.append(compare(topic, [(_stamp_key(cls, m, i), m) for i, m in enumerate(rec)],
                             [(_stamp_key(cls, m, i), m) for i, m in enumerate(new)],
                             args.tolerance))
    ok = all(d.same(args.tolerance) for d in diffs) and bool(diffs)
    node_names = rerun.names
    report = {"file": str(out), "nodes": node_names,
              "inputs_fed": fed, "step_timeouts": rerun.timeouts, "cpu_wall_s": round(wall, 3),
              "same": ok, "topics": [d.__dict__ for d in diffs]}
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(f"re-ran {', '.join(node_names)} on {fed} recorded messages in {wall:.1f} s "
              f"({rerun.timeouts} steps timed out); outputs in {out}")
        _print_diffs(diffs, args.tolerance)
        if not diffs:
            print("  no output of the re-run nodes was recorded: nothing to compare")
    return 0 if ok else 1


def _write_rerun(src: str, out: Path, rerun: _Rerun, qos_to_dict: Any) -> None:
    """Every recorded message, and the re-run outputs under ``/rerun/<topic>``."""
    info = mcap_io.read_info(src)
    writer = mcap_io.McapWriter(out, compression=mcap_io.default_compression(),
                                library="omni-replay rerun")
    prov = dict(info.metadata.get(mcap_io.METADATA_NAME, {}))
    prov["rerun_of"] = str(src)
    prov["rerun_nodes"] = json.dumps(rerun.names)
    writer.add_metadata(mcap_io.METADATA_NAME, prov)
    channels: dict[str, int] = {}
    for t in info.topics:
        channels[t.topic] = writer.channel(t.topic, t.type, mcap_io.qos_yaml(t.qos))
    for topic, (type_name, qos) in rerun.output_types.items():
        channels["/rerun" + topic] = writer.channel("/rerun" + topic, type_name,
                                                    mcap_io.qos_yaml([qos_to_dict(qos)]))
    recorded = ((m.log_time, m.topic, m.data) for m in mcap_io.read_messages(src))
    outputs = (("/rerun" + topic, t, data) for t, topic, data in rerun.outputs)
    for log_time, topic, data in heapq.merge(recorded, ((t, tp, d) for tp, t, d in outputs)):
        writer.write(channels[topic], data, log_time)
    writer.close()


# -- diff -------------------------------------------------------------------------------------
def _by_topic(path: str, topics: Sequence[str] | None) -> dict[str, tuple[str, list[bytes]]]:
    """(type, CDR of each message in log time order) per topic of a recording, in one pass."""
    out: dict[str, tuple[str, list[bytes]]] = {}
    warnings: list[str] = []
    for m in mcap_io.read_messages(path, topics, warnings=warnings):
        if topics is None and m.topic in _UNSEEN:
            continue
        out.setdefault(m.topic, (m.type, []))[1].append(m.data)
    for w in warnings:
        print(f"warning: {path}: {w}", file=sys.stderr)
    return out


def diff_recordings(a: str, b: str, topics: Sequence[str] | None = None,
                    tolerance: float = 1e-9) -> list[TopicDiff]:
    """Every topic of either recording (or ``topics``) compared: decoded messages paired by
    header stamp (module docstring). A topic whose type differs, or cannot be imported,
    differs as a whole. A topic whose messages are the same bytes in the same order is the
    same without decoding them: two 30 s single-process matches (108 topics, all the same, 104
    of them byte for byte) took 28.3 s to compare before, 3.0 s with it. rclpy leaves its
    padding bytes as they were in memory, so a topic it serialized may differ in bytes and not
    in values (there: the role statuses and kick aims): those are decoded and compared field by
    field, as are all topics that differ."""
    from rclpy.serialization import deserialize_message

    from omni_bringup.recorder import message_class

    side_a, side_b = _by_topic(a, topics), _by_topic(b, topics)
    diffs = []
    for topic in sorted(set(side_a) | set(side_b)):
        type_a, data_a = side_a.get(topic, ("", []))
        type_b, data_b = side_b.get(topic, ("", []))
        cls = message_class(type_a or type_b)
        if (type_a and type_b and type_a != type_b) or cls is None:
            why = f"types {type_a or '-'} and {type_b or '-'}" if cls is not None else \
                f"type {type_a or type_b} cannot be imported"
            diffs.append(TopicDiff(topic, len(data_a), len(data_b), first_divergence=why))
            continue
        if data_a == data_b:  # byte for byte (this stack's writers pad with zeros): no decoding
            diffs.append(TopicDiff(topic, len(data_a), len(data_b), compared=len(data_a)))
            continue
        keyed = [[(_stamp_key(cls, m, i), m) for i, m in
                  enumerate(deserialize_message(d, cls) for d in data)]
                 for data in (data_a, data_b)]
        d = compare(topic, keyed[0], keyed[1], tolerance, labels=("A", "B"))
        if "header" not in cls.get_fields_and_field_types():
            d.first_key = None
        diffs.append(d)
    return diffs


def _diff(args: argparse.Namespace) -> int:
    diffs = diff_recordings(args.a, args.b, args.topics, args.tolerance)
    ok = all(d.same(args.tolerance) for d in diffs)
    parted = [d for d in diffs if not d.same(args.tolerance) and d.first_key is not None]
    first = min(parted, key=lambda d: d.first_key or 0) if parted else None
    if args.json:
        print(json.dumps({"a": args.a, "b": args.b, "same": ok,
                          "first": first.topic if first else None,
                          "topics": [d.__dict__ for d in diffs]}, indent=1))
    else:
        _print_diffs(diffs, args.tolerance, labels=("A", "B"))
        differ = sum(1 for d in diffs if not d.same(args.tolerance))
        print(f"{len(diffs)} topics, {differ} differ" + (
            f"; the runs part at {(first.first_key or 0) / 1e9:.3f} s on {first.topic} "
            f"(its first divergence: {first.first_divergence})" if first else ""))
    return 0 if ok else 1


# -- command line -----------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="omni-replay", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="topics, types, counts, duration of a recording")
    p.add_argument("file")
    p = sub.add_parser("play", help="publish a recording onto live topics")
    p.add_argument("file")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    p.add_argument("--start", type=float, default=0.0, help="seconds after the first message")
    p.add_argument("--stop", type=float, default=None, help="seconds after the first message")
    p.add_argument("--topics", nargs="+", help="topics to play (default all)")
    p.add_argument("--loop", action="store_true", help="play again from --start at the end")
    p.add_argument("--delay", type=float, default=2.0,
                   help="wall seconds to wait at most for every topic to have a subscriber "
                        "before the first message")
    p.add_argument("--clock-rate", type=float, default=100.0,
                   help="Hz of the /clock made from the log time when none was recorded "
                        "(0: none)")
    p.add_argument("--domain-id", type=int, default=None)
    p = sub.add_parser("rerun", help="run nodes on the recorded inputs and compare")
    p.add_argument("file")
    p.add_argument("--nodes", required=True, help="comma-separated registry names, e.g. "
                   "localization,world_model")
    p.add_argument("--namespace", action="append", help="namespace of the nodes when the "
                   "recording's metadata does not name them (repeatable)")
    p.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE",
                   help="run a node with a changed parameter (repeatable; VALUE in YAML)")
    p.add_argument("--out", help="output MCAP (default FILE.rerun.mcap)")
    p.add_argument("--tolerance", type=float, default=1e-9,
                   help="largest accepted difference of a numeric field")
    p.add_argument("--step-timeout", type=float, default=5.0,
                   help="wall seconds to wait for the nodes to process one input")
    p.add_argument("--json", action="store_true", help="the report as JSON on stdout")
    p.add_argument("--domain-id", type=int, default=None)
    p = sub.add_parser("diff", help="compare two recordings topic by topic")
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--topics", nargs="+", help="topics to compare (default all)")
    p.add_argument("--tolerance", type=float, default=1e-9,
                   help="largest accepted difference of a numeric field")
    p.add_argument("--json", action="store_true", help="the report as JSON on stdout")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if getattr(args, "rate", 1.0) <= 0 or not math.isfinite(getattr(args, "rate", 1.0)):
        print("omni-replay: error: --rate must be a positive number", file=sys.stderr)
        return 2
    handlers = {"info": _info, "play": _play, "rerun": _rerun, "diff": _diff}
    try:
        return handlers[args.command](args)
    except mcap_io.RecordingError as err:
        print(f"omni-replay: error: {err}", file=sys.stderr)
        return 1
    except ValueError as err:
        print(f"omni-replay: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        os._exit(0)


if __name__ == "__main__":
    sys.exit(main())
