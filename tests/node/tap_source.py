"""A process of two nodes for test_tap.py, run by ``run_nodes`` (so it has a tap and
intra-process delivery): ``source`` publishes /tap/count (a counter to 300, 100 Hz, from when a
recorder asks the process's tap for /tap/echo) and latches /tap/latched once; ``echo`` takes
/tap/count in-process and publishes each value on /tap/echo, and latches /tap/report (JSON,
std_msgs/String) when the source is done: what it got, and the topics the tap was asked for.

With ``--stop-after-batch`` the source publishes /tap/last once after the echo's report and stops
the process (SIGINT) in the round whose end sends it in a batch: the process stops with nothing
left to send, a batch having just gone out. ``--count N`` counts to N instead of 300."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from rclpy.clock import Clock, ClockType
from std_msgs.msg import String, UInt32

from omni_runtime import qos, tap
from omni_runtime.node import OmniNode
from omni_runtime.process import NodeSpec, run_nodes

_WALL = Clock(clock_type=ClockType.STEADY_TIME)
COUNT = int(sys.argv[sys.argv.index("--count") + 1]) if "--count" in sys.argv else 300
STOP_AFTER_BATCH = "--stop-after-batch" in sys.argv
_reported = [False]  # the echo has latched its report (the two nodes share the process)


class Source(OmniNode):
    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self.n = 0
        self.started = False
        self.data = self.create_publisher(UInt32, "/tap/count", qos.STREAM)
        self.last = self.create_publisher(UInt32, "/tap/last", qos.STREAM)
        self.last_sent = False
        self.create_publisher(String, "/tap/latched", qos.LATCHED).publish(String(data="kept"))
        self.create_timer(0.01, self._tick, clock=_WALL)

    def _tick(self) -> None:
        own = tap.for_context(self.context)
        if STOP_AFTER_BATCH and _reported[0] and own is not None:
            if not self.last_sent:
                self.last.publish(UInt32(data=COUNT))  # kept until the next batch
                self.last_sent = True
            if not own._kept or time.monotonic() - own._flushed >= tap.PERIOD:
                # (nearly always the latter: this round's end sends the batch, then it stops)
                os.kill(os.getpid(), signal.SIGINT)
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
            _reported[0] = True


if __name__ == "__main__":
    sys.exit(run_nodes([NodeSpec("__main__:Source", "source"),
                        NodeSpec("__main__:Echo", "echo")]))
