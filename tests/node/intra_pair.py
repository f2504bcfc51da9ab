"""A process of three nodes for test_intra_process.py: ``source`` publishes /intra/data (a
counter to 300, 100 Hz, from when it has two readers) and latches /intra/latched once; ``sink``
counts what it gets on /intra/data (from ``source`` in-process, and from the test in its own
process) and on /intra/latched, and what two raw subscriptions of /intra/data get (bytes or the
message: one made with ``local_messages``);
``late`` subscribes to /intra/latched 1 s after the start. Each second the sink reports on
/intra/report as JSON (std_msgs/String), with the sizes of the shared-memory segments the
process maps (:mod:`omni_runtime.dds_profile`)."""

from __future__ import annotations

import json
import os
import sys
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String, UInt32

from omni_runtime import intra, qos
from omni_runtime.node import OmniNode
from omni_runtime.process import NodeSpec, run_nodes

_WALL = Clock(clock_type=ClockType.STEADY_TIME)
LATE_LATCHED: list[str] = []  # what ``late`` got


class Source(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self.n = 0
        self.data = self.create_publisher(UInt32, "/intra/data", qos.STREAM)
        self.create_publisher(String, "/intra/latched", qos.LATCHED).publish(String(data="kept"))
        self.create_timer(0.01, self._tick, clock=_WALL)

    def _tick(self) -> None:
        # starts when both readers are there: the sink (local) and the test's (remote)
        # (the sink's three subscriptions and the test's)
        if self.n < 300 and self.data.get_subscription_count() >= 4:
            self.n += 1
            self.data.publish(UInt32(data=self.n))


class Sink(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self.seen: Counter[int] = Counter()
        self.latched: list[str] = []
        self.sub = self.create_subscription(UInt32, "/intra/data", self._on, qos.STREAM)
        self.raw: dict[str, Counter[str]] = {"plain": Counter(), "local_messages": Counter()}
        for kind, local in (("plain", False), ("local_messages", True)):
            self.create_subscription(
                UInt32, "/intra/data",
                lambda m, k=kind: self.raw[k].update(["bytes" if isinstance(m, bytes)
                                                      else type(m).__name__]),
                qos.STREAM, raw=True, local_messages=local)
        self.create_subscription(String, "/intra/latched", lambda m: self.latched.append(m.data),
                                 qos.LATCHED)
        self.report = self.create_publisher(String, "/intra/report", qos.LATCHED)
        self.create_timer(1.0, self._report, clock=_WALL)

    def _on(self, msg: UInt32) -> None:
        self.seen[msg.data] += 1

    def _report(self) -> None:
        bus = intra.for_context(self.context)
        self.report.publish(String(data=json.dumps({
            "intra": bus is not None,
            "own": sum(v for k, v in self.seen.items() if k <= 300),
            "distinct_own": sum(1 for k in self.seen if k <= 300),
            "from_test": sum(v for k, v in self.seen.items() if k > 1000),
            "duplicates": sum(v - 1 for v in self.seen.values() if v > 1),
            "latched": self.latched, "late_latched": LATE_LATCHED, "raw": self.raw,
            "publishers_seen": self.sub.get_publisher_count(),
            "profile_env": os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE"),
            "shm_segments": _shm_segments(),
        })))


def _shm_segments() -> list[int]:
    """The sizes of the Fast DDS shared-memory segments this process maps (its own and its
    peers'; not the ports)."""
    with open("/proc/self/maps") as f:
        names = {line.split()[-1] for line in f if "/dev/shm/fastrtps_" in line}
    return sorted(os.stat(n).st_size for n in names
                  if "fastrtps_port" not in n and os.path.exists(n))


class Late(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self._timer = self.create_timer(1.0, self._subscribe, clock=_WALL)

    def _subscribe(self) -> None:
        self.destroy_timer(self._timer)
        self.create_subscription(String, "/intra/latched", lambda m: LATE_LATCHED.append(m.data),
                                 qos.LATCHED)


if __name__ == "__main__":
    sys.exit(run_nodes([NodeSpec("__main__:Source", "source"), NodeSpec("__main__:Sink", "sink"),
                        NodeSpec("__main__:Late", "late")]))
