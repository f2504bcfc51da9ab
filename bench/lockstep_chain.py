"""Lockstep messaging ceiling of the runtime (ENVIRONMENT.md's prototype, on omni_runtime).

One "sim" process publishes a tick (``JointState``) to 8 robots; each robot process runs a 3-node
chain (encoders -> odometry -> pose -> voltages) that only relays stamps; the sim waits for all 8
``MotorVoltages`` of tick k before it publishes tick k+1. Prints ticks per second for the
runtime's LeanExecutor and for rclpy's stock SingleThreadedExecutor, from the same run.

    python bench/lockstep_chain.py [--robots 8] [--ticks 2000] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from omni_msgs.msg import MotorVoltages  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from bench.machine import DOMAIN_ID  # noqa: E402
from omni_runtime import qos  # noqa: E402
from omni_runtime.node import OmniNode  # noqa: E402
from omni_runtime.params import Param  # noqa: E402
from omni_runtime.process import NodeSpec  # noqa: E402


class TickSource(OmniNode):
    """Publishes tick k to every robot, waits for all their voltages for k, then k+1."""

    PARAMS = (
        Param("robots", ["/cyan/r1"], "robot namespaces"),
        Param("ticks", 1000, "ticks to run", min=1, max=10_000_000),
        Param("result_file", "/tmp/lockstep.json", "where to write the figures"),
    )

    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        robots = self.params["robots"]
        self._pubs = [self.create_publisher(JointState, f"{ns}/joint_states", qos.SENSOR)
                      for ns in robots]
        self._subs = [self.create_subscription(MotorVoltages, f"{ns}/motor_voltages",
                                               self._on_voltages, qos.COMMAND)
                      for ns in robots]
        self._tick = 0
        self._answered = 0
        self._started = 0.0
        self._done = False
        self._wait = self.create_timer(0.2, self._start_when_connected)

    def _start_when_connected(self) -> None:
        if all(p.get_subscription_count() > 0 for p in self._pubs) and all(
                s.get_publisher_count() > 0 for s in self._subs):
            self._wait.cancel()
            time.sleep(0.5)  # let discovery settle before timing
            self._started = time.perf_counter()
            self._publish()

    def _publish(self) -> None:
        msg = JointState(name=["o1", "o2", "o3"], position=[0.0, 0.0, 0.0])
        msg.header.stamp.sec = self._tick // 100
        msg.header.stamp.nanosec = (self._tick % 100) * 10_000_000
        self._answered = 0
        for pub in self._pubs:
            pub.publish(msg)

    def _on_voltages(self, msg: MotorVoltages) -> None:
        if self._done or _tick_of(msg.header.stamp) != self._tick:
            return
        self._answered += 1
        if self._answered < len(self._pubs):
            return
        self._tick += 1
        if self._tick >= self.params["ticks"]:
            elapsed = time.perf_counter() - self._started
            Path(self.params["result_file"]).write_text(json.dumps(
                {"ticks": self._tick, "seconds": elapsed, "ticks_per_s": self._tick / elapsed}))
            self._done = True
            return
        self._publish()


def _tick_of(stamp: Any) -> int:
    return int(stamp.sec * 100 + stamp.nanosec // 10_000_000)


class EncoderRelay(OmniNode):
    """joint_states -> odom, stamp copied."""

    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self._pub = self.create_publisher(Odometry, "odom", qos.SENSOR)
        self.create_subscription(JointState, "joint_states", self._on, qos.SENSOR)

    def _on(self, msg: JointState) -> None:
        out = Odometry()
        out.header.stamp = msg.header.stamp
        self._pub.publish(out)


class PoseRelay(OmniNode):
    """odom -> pose, stamp copied."""

    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self._pub = self.create_publisher(PoseWithCovarianceStamped, "pose", qos.SENSOR)
        self.create_subscription(Odometry, "odom", self._on, qos.SENSOR)

    def _on(self, msg: Odometry) -> None:
        out = PoseWithCovarianceStamped()
        out.header.stamp = msg.header.stamp
        self._pub.publish(out)


class VoltageRelay(OmniNode):
    """pose -> motor_voltages, stamp copied."""

    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self._pub = self.create_publisher(MotorVoltages, "motor_voltages", qos.COMMAND)
        self.create_subscription(PoseWithCovarianceStamped, "pose", self._on, qos.SENSOR)

    def _on(self, msg: PoseWithCovarianceStamped) -> None:
        out = MotorVoltages()
        out.header.stamp = msg.header.stamp
        self._pub.publish(out)


def chain_specs(robots: int, ticks: int, result_file: str) -> list[NodeSpec]:
    """Node specs of the prototype, grouped one process per robot plus one for the sim."""
    names = [f"/{'cyan' if i < 4 else 'magenta'}/r{i % 4 + 1}" for i in range(robots)]
    specs = [NodeSpec("bench.lockstep_chain:TickSource", "sim", "", {
        "robots": names, "ticks": ticks, "result_file": result_file}, group="sim")]
    for ns in names:
        for cls, name in (("EncoderRelay", "odometry"), ("PoseRelay", "localization"),
                          ("VoltageRelay", "control")):
            specs.append(NodeSpec(f"bench.lockstep_chain:{cls}", name, ns, group=ns))
    return specs


def measure(executor: str, robots: int, ticks: int, grouping: str = "per-robot") -> dict[str, Any]:
    """Run the chain with ``executor`` and return its figures."""
    from omni_bringup.launcher import Supervisor, group_nodes

    result = Path(tempfile.mkdtemp(prefix="omni-bench-")) / "result.json"
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(DOMAIN_ID))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env.get('PYTHONPATH', '')}"
    sup = Supervisor(group_nodes(chain_specs(robots, ticks, str(result)), grouping),
                     env=env, restart=False, executor=executor, log=lambda _m: None)
    sup.start()
    deadline = time.monotonic() + 300.0
    try:
        while not result.exists() and time.monotonic() < deadline and sup.failed is None:
            sup.poll()
            time.sleep(0.1)
        time.sleep(0.1)
        if not result.exists():
            raise RuntimeError(f"chain with {executor} executor did not finish: {sup.failed}")
        return {"executor": executor, "grouping": grouping, "robots": robots,
                **json.loads(result.read_text())}
    finally:
        sup.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robots", type=int, default=8)
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = [measure(kind, args.robots, args.ticks) for kind in ("lean", "stock")]
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"lockstep chain, {args.robots} robots x 3 nodes, one process per robot:")
        for row in rows:
            print(f"  {row['executor']:6s} executor: {row['ticks_per_s']:7.1f} ticks/s "
                  f"({row['ticks']} ticks in {row['seconds']:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
