"""A process of two nodes for test_tap.py, run by ``run_nodes`` (so it has a tap and
intra-process delivery): ``source`` publishes /tap/count (a counter to 300, 100 Hz, from when a
recorder asks the process's tap for /tap/echo) and latches /tap/latched once; ``echo`` takes
/tap/count in-process and publishes each value on /tap/echo, and latches /tap/report (JSON,
std_msgs/String) when the source is done: what it got, and the topics the tap was asked for."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String, UInt32

from omni_runtime import qos, tap
from omni_runtime.node import OmniNode
from omni_runtime.process import NodeSpec, run_nodes

_WALL = Clock(clock_type=ClockType.STEADY_TIME)
COUNT = 300


class Source(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self.n = 0
        self.started = False
        self.data = self.create_publisher(UInt32, "/tap/count", qos.STREAM)
        self.create_publisher(String, "/tap/latched", qos.LATCHED).publish(String(data="kept"))
        self.create_timer(0.01, self._tick, clock=_WALL)

    def _tick(self) -> None:
        own = tap.for_context(self.context)
        self.started = self.started or (own is not None and "/tap/echo" in own.wanted)
        if self.n < COUNT and self.started:
            self.n += 1
            self.data.publish(UInt32(data=self.n))


class Echo(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self.got: list[int] = []
        self.echo = self.create_publisher(UInt32, "/tap/echo", qos.STREAM)
        self.report = self.create_publisher(String, "/tap/report", qos.LATCHED)
        self.create_subscription(UInt32, "/tap/count", self._on, qos.STREAM)

    def _on(self, msg: UInt32) -> None:
        self.got.append(msg.data)
        self.echo.publish(UInt32(data=msg.data))
        if msg.data == COUNT:
            own = tap.for_context(self.context)
            self.report.publish(String(data=json.dumps({
                "got": self.got, "wanted": sorted(own.wanted) if own is not None else None})))


if __name__ == "__main__":
    sys.exit(run_nodes([NodeSpec("__main__:Source", "source"), NodeSpec("__main__:Echo", "echo")]))
