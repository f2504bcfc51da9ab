"""What one cross-process message costs the publisher (issue 7: where the match's CPU goes).

    python bench/bench_publish.py [--count 400] [--profile stack|default] [--domain-id 101]

A reader process (this file with ``--reader``) subscribes to three topics the simulator publishes
for every robot: ``sensor_msgs/Image`` (240 x 240 rgb8, the IMAGE QoS), ``sensor_msgs/JointState``
(three encoders, SENSOR) and ``omni_msgs/KickerState`` (three heads, SENSOR), and one the
localization publishes to its team's world model: ``omni_msgs/LocalWorld`` (a ball and seven
obstacles, STATE). This process then
publishes ``--count`` messages of each, 2 ms apart (one at a time, as in a lockstep tick), and
prints the median wall time of: building the message in Python, ``publish(msg)``,
``serialize_message`` (with a build) and ``publish(bytes)`` of the serialized message (rmw and
Fast DDS alone); and what a message costs the reader, which spins the stack's
:class:`~omni_runtime.executor.LeanExecutor` with a callback that does nothing: the CPU time of
its main thread (woken, the wait set, the take and the message made in Python) and of its other
threads (Fast DDS's shared-memory listener), per message (``/proc``, clock ticks of 10 ms: a
figure to some microseconds).
Both processes run with the stack's Fast DDS profile (:mod:`omni_runtime.dds_profile`) or with
Fast DDS's defaults (``--profile default``). Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.machine import DOMAIN_ID  # noqa: E402  (the checkout's root first)


def _kinds() -> dict[str, tuple[type, Callable[[], Any], Any]]:
    import numpy as np
    from omni_msgs.msg import KickerHead, KickerState, LocalWorld, WorldObject
    from sensor_msgs.msg import Image, JointState

    from omni_runtime import qos

    frame = np.random.default_rng(1).integers(0, 255, (240, 240, 3), np.uint8)

    def image() -> Image:
        m = Image(height=240, width=240, encoding="rgb8", step=720)
        m.header.frame_id = "cyan/r1/base_link"
        m.data = frame.tobytes()
        return m

    def joints() -> JointState:
        m = JointState(name=["odo1", "odo2", "odo3"], position=[1.0, 2.0, 3.0])
        m.header.frame_id = "cyan/r1/base_link"
        return m

    def kicker() -> KickerState:
        m = KickerState(kicks=1, last_request_id=2, ball_head=KickerState.NO_HEAD)
        m.heads = [KickerHead(angle=2.1 * i, charged=True, charge=0.5) for i in range(3)]
        return m

    def local_world() -> LocalWorld:
        m = LocalWorld(team="cyan", robot="r1", pose_confidence=0.8, ball_visible=True)
        m.header.frame_id = "field"
        m.pose.covariance = [0.01] * 36
        m.ball = WorldObject(kind=WorldObject.BALL, confidence=0.9, covariance=[0.01] * 4)
        m.obstacles = [WorldObject(kind=WorldObject.OPPONENT, confidence=0.5,
                                   covariance=[0.02] * 4) for _ in range(7)]
        return m

    return {"image": (Image, image, qos.IMAGE), "joint_states": (JointState, joints, qos.SENSOR),
            "kicker_state": (KickerState, kicker, qos.SENSOR),
            "local_world": (LocalWorld, local_world, qos.STATE)}


def _reader() -> None:
    import rclpy
    from rclpy.node import Node

    from omni_runtime.executor import LeanExecutor

    rclpy.init()
    node = Node("bench_publish_reader")
    for kind, (msg_type, _make, profile) in _kinds().items():
        node.create_subscription(msg_type, f"/bench_publish/{kind}", lambda _m: None, profile)
    executor = LeanExecutor()  # the stack's executor, as a node process spins
    executor.add_node(node)
    with contextlib.suppress(KeyboardInterrupt, Exception):  # SIGTERM/SIGINT end it
        executor.spin()


def _serialized(make: Callable[[], Any]) -> bytes:
    from rclpy.serialization import serialize_message

    data: bytes = serialize_message(make())
    return data


def _two_steps(first: Callable[[], Any], then: Callable[[Any], None]) -> tuple[float, float]:
    """Wall times of ``first()`` and of ``then`` on its value; then 2 ms of rest."""
    t0 = time.perf_counter()
    value = first()
    t1 = time.perf_counter()
    then(value)
    t2 = time.perf_counter()
    time.sleep(0.002)
    return t1 - t0, t2 - t1


def _median_us(values: list[float]) -> float:
    return statistics.median(values) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=400, help="messages per kind and way")
    ap.add_argument("--profile", choices=("stack", "default"), default="stack")
    ap.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    ap.add_argument("--reader", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.reader:
        _reader()
        return
    from omni_runtime.dds_profile import PROFILE_VARS, process_profile

    # both processes (the reader inherits it) on the profile asked for, nothing of the caller's
    for var in (*PROFILE_VARS, "FASTDDS_BUILTIN_TRANSPORTS"):
        os.environ.pop(var, None)
    os.environ.update(ROS_DOMAIN_ID=str(args.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    if args.profile == "stack":
        os.environ[PROFILE_VARS[0]] = str(process_profile(None, intra_process=False))
    reader = subprocess.Popen([sys.executable, __file__, "--reader"])
    try:
        _publish(args.count, args.profile, reader.pid)
    finally:
        reader.terminate()
        reader.wait(timeout=10)


def _publish(count: int, profile_name: str, reader: int) -> None:
    import rclpy
    from rclpy.node import Node

    from omni_bringup.procstat import thread_cpu_seconds

    rclpy.init()
    node = Node("bench_publish")
    kinds = _kinds()
    pubs = {k: node.create_publisher(t, f"/bench_publish/{k}", q)
            for k, (t, _m, q) in kinds.items()}
    end = time.monotonic() + 20.0
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        if time.monotonic() > end:
            raise SystemExit("the reader process did not match within 20 s")
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)  # the reader matches us too
    print(f"publish to one reader in another process, {profile_name} Fast DDS profile, "
          f"median of {count} (us)")
    print(f"{'message':14s} {'build':>7s} {'publish(msg)':>13s} {'serialize':>10s} "
          f"{'publish(bytes)':>15s} {'reader main':>12s} {'reader DDS':>11s}")
    for kind, (_type, make, _qos) in kinds.items():
        pub = pubs[kind]
        build, whole, ser, raw = [], [], [], []
        main0, dds0 = thread_cpu_seconds(reader)
        for _ in range(count):
            t_build, t_whole = _two_steps(make, pub.publish)
            t_ser, t_raw = _two_steps(functools.partial(_serialized, make), pub.publish)
            build.append(t_build)
            whole.append(t_whole)
            ser.append(t_ser)  # with the build, as above
            raw.append(t_raw)
        time.sleep(0.2)  # the reader takes the last ones
        main1, dds1 = thread_cpu_seconds(reader)
        per = 1e6 / (2 * count)  # both ways' messages
        print(f"{kind:14s} {_median_us(build):7.0f} {_median_us(whole):13.0f} "
              f"{_median_us(ser):10.0f} {_median_us(raw):15.0f} {(main1 - main0) * per:12.0f} "
              f"{(dds1 - dds0) * per:11.0f}")
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
