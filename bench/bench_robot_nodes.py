"""CPU of one robot's nodes per simulated second, by node, without DDS between them.

    python bench/bench_robot_nodes.py [--seconds 10] [--no-vision] [--digest] [--json]
    python bench/bench_robot_nodes.py --recording match.mcap [--namespace /cyan/r1] [--digest]
                                      [--repeat 5]

The nodes of :func:`omni_bringup.stack.robot_stack` (play, as in the 4v4 match) are created in one
process and one Context, but no executor spins them: every publisher's ``publish`` is replaced by
a direct call of the callbacks of the same topic among these nodes (what intra-process delivery
will do; nothing goes through DDS), and the "simulator" here feeds, tick by tick (100 Hz): the
passive-wheel encoders of a robot driving a loop (eq. 39 inverted), at 30 Hz the omni-camera
image of that pose (rendered before timing by ``sim_bridge.camera``), a kicker state and a team
world model (ball ahead of the robot). A role assignment (attacker) and a referee state come once
at the start.

Each callback's own CPU time (``time.process_time_ns``, the time of the callbacks it triggers
taken out) is summed per node. Printed: CPU ms per sim second per node and in total, and
microseconds per call per callback. Messaging through DDS (take, publish to other processes) and
the executor are not in these figures; bench/bench_match.py measures the whole. With ``--digest``
it also prints a hash of everything published per topic (every field, floats by their bits): a
change that claims to keep the outputs must keep the hashes. Asserts nothing.

With ``--recording FILE.mcap`` (a match recorded with ``--record``) it re-runs instead the 100 Hz
chain of every robot (odometry, localization, control, with the recording's parameters) on the
recorded joint_states, observations and motion goals, delivered directly in log time order: the
same figures per node (CPU ms per sim s summed over the robots), and with ``--digest`` the hashes
of the chain's outputs on real match inputs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import struct
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

import numpy as np
import rclpy
from omni_msgs.msg import (
    KickerHead,
    KickerState,
    RefereeState,
    RobotState,
    Role,
    RoleAssignment,
    RoleAssignmentEntry,
    TeamWorldModel,
)
from rclpy.context import Context
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image, JointState

from omni_bringup.stack import robot_stack
from omni_kinematics.geometry import RobotParams
from omni_kinematics.odometry import passive_wheel_matrix
from omni_runtime.field import FieldGeometry
from omni_runtime.node import sec_to_stamp
from omni_runtime.process import load_class
from omni_vision.mirror import MirrorModel
from role_engine.engine import ATTACKER
from sim_bridge.camera import OmniCameraRenderer, RobotDisc

NS = "/cyan/r1"
DT = 0.01
CAMERA_EVERY = 3  # ticks: 30 Hz at 100 Hz (the bridge's frame_due rule gives the same count)


def _path(t: float) -> tuple[float, float, float]:
    """The robot's true pose: a 3 m x 2 m ellipse in 12 s, turning slowly."""
    w = 2.0 * math.pi / 12.0
    return (3.0 * math.cos(w * t) - 1.0, 2.0 * math.sin(w * t), 0.3 * math.sin(0.5 * t))


class _Timer:
    """Exclusive CPU time per key over nested calls."""

    def __init__(self) -> None:
        self.total: dict[str, int] = defaultdict(int)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[list[int]] = []  # [start, child time]

    def wrap(self, key: str, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        def timed(msg: Any) -> None:
            frame = [time.process_time_ns(), 0]
            self._stack.append(frame)
            try:
                fn(msg)
            finally:
                self._stack.pop()
                spent = time.process_time_ns() - frame[0]
                self.total[key] += spent - frame[1]
                self.calls[key] += 1
                if self._stack:
                    self._stack[-1][1] += spent
        return timed


def _connect(specs: list[Any], context: Context, timer: _Timer, digest: bool,
             hashes: dict[str, Any]) -> tuple[list[Any], dict[str, list[Callable[[Any], None]]]]:
    """The nodes of ``specs`` in ``context``, each publisher calling the (timed) callbacks of
    the same topic among them directly; with ``digest`` what goes out is hashed per topic."""
    routes: dict[str, list[Callable[[Any], None]]] = defaultdict(list)
    nodes = []
    for spec in specs:
        node = load_class(spec.cls)(spec.name, namespace=spec.namespace, context=context,
                                    parameter_overrides=spec.parameters)
        nodes.append(node)
        for sub in node.subscriptions:
            timed = timer.wrap(f"{spec.name}.{sub.callback.__name__}", sub.callback)
            # a raw subscription gets the bytes, as DDS would deliver them (serialized here,
            # outside the node's timing)
            routes[sub.topic_name].append(_serialized(timed) if sub.raw else timed)
    for node in nodes:
        for pub in node.publishers:
            def deliver(msg: Any, topic: str = pub.topic_name) -> None:
                if digest and topic != "/diagnostics":
                    hashes.setdefault(topic, hashlib.sha256()).update(_digest_bytes(msg))
                for cb in routes.get(topic, ()):
                    cb(msg)
            pub.publish = deliver
    return nodes, routes


def _digest_bytes(msg: Any) -> bytes:
    """A message's fields, floats by their bits (a numpy array's repr rounds them)."""
    out = []
    stack = [msg]
    while stack:
        m = stack.pop()
        if hasattr(m, "get_fields_and_field_types"):
            stack.extend(getattr(m, f) for f in reversed(list(m.get_fields_and_field_types())))
        elif isinstance(m, np.ndarray):
            out.append(m.tobytes())
        elif isinstance(m, list | tuple):
            stack.extend(reversed(m))
        elif isinstance(m, float):
            out.append(struct.pack("<d", m))
        else:
            out.append(repr(m).encode())
    return b"|".join(out)


@contextmanager
def _chain(specs: list[Any], digest: bool) -> Iterator[tuple[list[Any], Any, _Timer,
                                                               dict[str, Any]]]:
    """``specs``' nodes in a fresh context, connected (:func:`_connect`): (nodes, routes, timer,
    hashes); destroyed with the context afterwards."""
    context = Context()
    rclpy.init(context=context)
    timer = _Timer()
    hashes: dict[str, Any] = {}
    nodes: list[Any] = []
    try:
        nodes, routes = _connect(specs, context, timer, digest, hashes)
        yield nodes, routes, timer, hashes
    finally:
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()


def _digests(hashes: dict[str, Any]) -> dict[str, str]:
    return {k: v.hexdigest()[:16] for k, v in sorted(hashes.items())}


def run(seconds: float, vision: bool, digest: bool = False) -> dict[str, Any]:
    specs = robot_stack(NS, _path(0.0), vision=vision, play=True, localize=True)
    with _chain(specs, digest) as (_nodes, routes, timer, hashes):
        out = _feed(seconds, vision, routes, timer)
        if digest:
            out["digests"] = _digests(hashes)
        return out


#: the nodes re-run on a recording: the 100 Hz chain of each robot
CHAIN = ("odometry", "localization", "control")


def run_recording(path: str, namespaces: list[str] | None, digest: bool = False
                  ) -> dict[str, Any]:
    """The chain's nodes (:data:`CHAIN`, with the recording's parameters) of every robot of a
    recorded match (or of ``namespaces``), fed the recorded messages of the topics they take
    and no chain node publishes (joint_states, observations, motion_goal) in log time order,
    one after the other; no DDS, no executor (a pose held for its image's observations waits
    for the next message, not for a timer)."""

    from omni_bringup import mcap_io
    from omni_bringup.replay import _node_specs

    info = mcap_io.read_info(path)
    specs = [s for s in _node_specs(info, CHAIN, namespaces or [])
             if not namespaces or s.namespace in namespaces]
    with _chain(specs, digest) as (nodes, routes, timer, hashes):
        published = {pub.topic_name for node in nodes for pub in node.publishers}
        inputs = sorted(set(routes) - published)
        classes = {t.topic: load_class(t.type.replace("/msg/", ".msg:"))
                   for t in info.topics if t.topic in inputs}
        msgs = [(m.topic, deserialize_message(m.data, classes[m.topic]))
                for m in mcap_io.read_messages(path, topics=inputs)]
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                  for _, m in msgs if hasattr(m, "header")]
        sim = stamps[-1] - stamps[0] if stamps else 0.0
        cpu0 = time.process_time()
        for topic, msg in msgs:
            _deliver(routes, topic, msg)
        cpu = time.process_time() - cpu0
        out = _figures(timer, max(sim, 1.0), cpu)
        out["robots"] = len({s.namespace for s in specs})
        out["messages_fed"] = len(msgs)
        if digest:
            out["digests"] = _digests(hashes)
        return out


def _serialized(callback: Callable[[Any], None]) -> Callable[[Any], None]:
    return lambda msg: callback(serialize_message(msg))


def _deliver(routes: dict[str, list[Callable[[Any], None]]], topic: str, msg: Any) -> None:
    for cb in routes.get(topic, ()):
        cb(msg)


def _feed(seconds: float, vision: bool, routes: dict[str, list[Callable[[Any], None]]],
          timer: _Timer) -> dict[str, Any]:
    ticks = round(seconds / DT)
    field, mirror = FieldGeometry(), MirrorModel()
    robot = RobotParams()
    ball = (2.5, 0.5)
    frames: dict[int, np.ndarray] = {}
    if vision:
        renderer = OmniCameraRenderer(field, mirror, noise_std=2.0, seed=1)
        others = [RobotDisc(-3.0, 1.5, team="magenta"), RobotDisc(1.0, -2.0, team="cyan")]
        for k in range(0, ticks + 1, CAMERA_EVERY):
            frames[k] = renderer.render(_path(k * DT), others, (*ball, field.ball_radius))
    referee = RefereeState(cyan_defends_negative_x=True)
    _deliver(routes, "/referee/state", referee)
    roles = RoleAssignment(team="cyan", sequence=1, assignments=[
        RoleAssignmentEntry(robot="r1", role=Role(id=ATTACKER))])
    _deliver(routes, "/cyan/role_assignment", roles)
    angles = np.zeros(3)
    prev = np.array(_path(0.0))
    cpu0 = time.process_time()
    for k in range(ticks + 1):
        t = k * DT
        pose = np.array(_path(t))
        twist = pose - prev
        twist[2] = math.remainder(twist[2], 2.0 * math.pi)
        angles = angles + passive_wheel_matrix(float(prev[2] + 0.5 * twist[2]), robot.odo_L,
                                               robot.odo_r, robot.odo_offset) @ twist
        prev = pose
        stamp = sec_to_stamp(t)
        js = JointState(name=["odo1", "odo2", "odo3"], position=[float(a) for a in angles])
        js.header.stamp = stamp
        if k % CAMERA_EVERY == 0:
            if vision:
                img = frames[k]
                im = Image(height=img.shape[0], width=img.shape[1], encoding="rgb8",
                           step=img.shape[1] * 3, data=img.tobytes())
                im.header.stamp = stamp
                _deliver(routes, f"{NS}/image", im)
            ks = KickerState(heads=[KickerHead(charged=True, charge=1.0)] * 3,
                             ball_head=KickerState.NO_HEAD)
            ks.header.stamp = stamp
            _deliver(routes, f"{NS}/kicker_state", ks)
        _deliver(routes, f"{NS}/joint_states", js)
        if k % CAMERA_EVERY == 0 and k > 0:
            model = TeamWorldModel(team="cyan", ball_known=True, robots=[
                RobotState(name="r1", x=float(pose[0]), y=float(pose[1]),
                           theta=float(pose[2]), active=True),
                RobotState(name="r2", x=1.0, y=-2.0, active=True)])
            model.header.stamp = stamp
            model.ball.position.x, model.ball.position.y = ball
            _deliver(routes, "/cyan/team_world_model", model)
    cpu = time.process_time() - cpu0
    return _figures(timer, ticks * DT, cpu)


def _figures(timer: _Timer, sim: float, cpu: float) -> dict[str, Any]:
    per_node: dict[str, float] = defaultdict(float)
    for key, ns in timer.total.items():
        per_node[key.split(".")[0]] += ns * 1e-6 / sim
    return {
        "sim_s": sim,
        "cpu_ms_per_sim_s": {k: round(v, 2) for k, v in sorted(per_node.items())},
        "callbacks_ms_per_sim_s": round(sum(per_node.values()), 2),
        "process_ms_per_sim_s": round(cpu * 1e3 / sim, 2),
        "us_per_call": {k: round(timer.total[k] * 1e-3 / timer.calls[k], 1)
                        for k in sorted(timer.total)},
        "calls_per_sim_s": {k: round(timer.calls[k] / sim, 1) for k in sorted(timer.calls)},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="sim seconds fed")
    parser.add_argument("--no-vision", action="store_true",
                        help="leave out vision and images (localization on odometry alone)")
    parser.add_argument("--digest", action="store_true",
                        help="print a hash of everything published per topic (to check that a "
                        "change keeps the outputs; the hashing inflates the timings)")
    parser.add_argument("--recording", metavar="FILE.mcap",
                        help="instead: re-run each robot's odometry, localization and control "
                        "on a recorded match's joint_states, observations and motion goals")
    parser.add_argument("--namespace", action="append",
                        help="with --recording: only these robots (e.g. /cyan/r1)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="run this many times (fresh nodes each) and print the run with the "
                        "least callback CPU: the machine's speed varies from run to run")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import cv2
    cv2.setNumThreads(1)
    def once() -> dict[str, Any]:
        if args.recording:
            return run_recording(args.recording, args.namespace, args.digest)
        return run(args.seconds, not args.no_vision, args.digest)

    out = min((once() for _ in range(max(1, args.repeat))),
              key=lambda r: r["callbacks_ms_per_sim_s"])
    what = (f"{out['robots']} robots' chains on {args.recording}" if args.recording
            else "one robot's nodes")
    if args.repeat > 1:
        what += f", best of {args.repeat} runs"
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{what}, {out['sim_s']:.1f} sim s, no DDS between them")
    print("CPU ms per sim s by node:")
    for k, v in out["cpu_ms_per_sim_s"].items():
        print(f"  {k:14s} {v:8.2f}")
    print(f"  {'callbacks':14s} {out['callbacks_ms_per_sim_s']:8.2f}   "
          f"(whole loop incl. the feeder: {out['process_ms_per_sim_s']:.2f})")
    for k, v in out.get("digests", {}).items():
        print(f"  digest {k:30s} {v}")
    print("us per call (calls per sim s):")
    for k, v in out["us_per_call"].items():
        print(f"  {k:40s} {v:8.1f}  ({out['calls_per_sim_s'][k]:.0f})")


if __name__ == "__main__":
    main()
