"""The recorder: every topic (or a selection) into one MCAP file (DESIGN.md "Recording").

``RecorderNode`` ("recorder" in the registry) discovers the graph's topics every
``discovery_period`` seconds and subscribes to each new one it is to record, raw (the CDR bytes
as they travelled), with a QoS every publisher matches: reliable if all of them offer reliable,
transient local if all of them are latched (so a latched value published before the recorder
joined is recorded too), a deep queue so a busy moment loses nothing. The file is written by
:class:`omni_bringup.mcap_io.McapWriter` in the ros2 profile; its docstring says what the file
holds. Times: ``log_time`` is the DDS reception time of the message (rmw's received timestamp,
system clock, taken when the sample reached the recorder's reader, not when the recorder got to
it, so the order of topics in a lockstep run is kept); ``publish_time`` is the message's
``header.stamp`` when its type starts with a Header (a Clock: its time), else the log time.

Messages are taken in rounds every ``batch_period`` (200 ms): a wake-up per message would cost a
wait set of every recorded topic per message (a 4v4 game: 134 topics, about 6700 messages per sim
second), and each round costs that wait set and an empty take per topic that had messages (in
one process, rounds of 65 messages cost ~2.4 us per message more than rounds of 260: 50 ms
against 200 ms of a match); the log times are the DDS reception times, so they do not change,
and a topic's queue (``queue_depth``) holds 5000 Hz of it between two rounds.

SIGINT/SIGTERM (the process runner takes what arrived, then destroys the node) write the
summary and the footer. A chunk
is closed and pushed to the operating system when it holds ``chunk_size`` bytes or is
``flush_period`` seconds old, so after a SIGKILL every chunk but the open one reads back: with
the defaults a killed recording loses at most its last second.

    omni-node recorder --ros-args -p path:=match.mcap -p "exclude:=['.*/image$']"
"""

from __future__ import annotations

import functools
import importlib
import json
import re
import subprocess
import sys
import time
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

from omni_bringup import mcap_io
from omni_runtime.node import OmniNode
from omni_runtime.params import Param, ParameterError
from omni_runtime.process import NodeSpec

__all__ = ["RecorderNode", "git_revision", "message_class", "provenance", "qos_to_dict",
           "recorder_command", "recorder_spec"]

_ROOT = Path(__file__).resolve().parents[1]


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


class RecorderNode(OmniNode):
    """Subscribes raw to the topics to record and writes them into ``path`` (module docstring)."""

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
        Param("batch_period", 0.2, "wall seconds between two rounds that take what arrived "
              "(0: a round per wake-up, which costs a wait set per message); log times are "
              "DDS reception times, so a later take changes none", min=0.0, max=1.0,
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
        self._subs: list[Any] = []
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discover_timer = self.create_timer(p["discovery_period"], self.discover,
                                                 clock=steady)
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

    def wants(self, topic: str) -> bool:
        if self._wanted and topic not in self._wanted:
            return False
        return not any(e.search(topic) for e in self._exclude)

    def discover(self) -> None:
        """Subscribe to every new topic to record that has a publisher."""
        if self.writer.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.recorded or not self.wants(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: no offered QoS to match yet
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
            msg_type = message_class(type_name)
            if msg_type is None:
                self.get_logger().error(f"not recording {topic}: type {type_name} not importable")
                self.recorded[topic] = -1
                continue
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
        writer = self.writer
        if writer.closed:
            return
        try:
            writer.write(channel_id, data, info["received_timestamp"] or time.time_ns(), None,
                         info["publication_sequence_number"] & 0xFFFFFFFF)
        except (OSError, ValueError, TypeError, KeyError) as err:
            self.write_errors += 1
            self.get_logger().error(f"write failed: {err!r}", throttle_duration_sec=2.0)

    def diagnostic_values(self) -> dict[str, str]:
        return {"topics": str(sum(1 for c in self.recorded.values() if c >= 0)),
                "messages": str(self.writer.messages),
                "bytes": str(self.writer.bytes),
                "write errors": str(self.write_errors)}

    def close(self) -> None:
        """Finish the file: last chunk, summary, footer."""
        if not self.writer.closed:
            try:
                self.writer.close()
            except (OSError, ValueError) as err:
                self.get_logger().error(f"finishing {self.writer.path} failed: {err}")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type``, or None when it cannot be imported."""
    package, _, name = type_name.replace("/msg/", "/").partition("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError, ValueError):
        return None
