"""The recorder, in its own process, on a real lockstep run: read back by rosbags and mcap_ros2.

The run: the pybullet bridge with one robot (camera on, markers on, pose from ground truth),
the robot's odometry and control nodes, a latched motion goal published before the recorder
starts. The recorder is ``omni-node recorder`` in a subprocess, as in a match.
"""

from __future__ import annotations

import itertools
import json
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from omni_msgs.msg import GroundTruth, MotionGoal, Waypoint

from omni_bringup import mcap_io
from omni_bringup.recorder import recorder_command
from omni_bringup.stack import CALIBRATED_GAINS
from omni_control.node import ControlNode
from omni_kinematics.node import OdometryNode
from omni_runtime import qos
from omni_runtime.testing import RosHarness
from sim_bridge.node import SimBridgeNode

ROOT = Path(__file__).resolve().parents[2]
NS = "/cyan/r1"


def start_recorder(ros: RosHarness, path: Path, **params: Any) -> subprocess.Popen[bytes]:
    """The recorder in its own process; returns once it is up (its /diagnostics arrive)."""
    log = open(path.with_suffix(".log"), "wb")  # noqa: SIM115 (the process owns it)
    proc = subprocess.Popen(recorder_command(path, **params), env=ros.env(), cwd=ROOT,
                            stdout=log, stderr=subprocess.STDOUT)
    diag = ros.subscribe(DiagnosticArray, "/diagnostics", qos.STATE)
    diag.wait(lambda m: any(s.name == "/recorder" for s in m.status), timeout=60.0,
              what="the recorder's diagnostics")
    return proc


def publish_goal(ros: RosHarness) -> None:
    """A latched line goal for the robot (published before the recorder starts)."""
    goal = ros.publisher(MotionGoal, f"{NS}/motion_goal", qos.LATCHED)
    goal.publish(MotionGoal(goal_id=1, type=MotionGoal.LINE, waypoints=[Waypoint(x=1.0, y=0.0)],
                            heading_mode=MotionGoal.HEADING_HOLD))


def run_robot(ros: RosHarness) -> tuple[SimBridgeNode, Any]:
    """Bridge + odometry + control of one robot; the ground-truth inbox of the test."""
    truth = ros.subscribe(GroundTruth, "/sim/ground_truth", qos.STREAM)
    ros.add_node(OdometryNode, "odometry", namespace=NS,
                 parameter_overrides={"publish_tf": False})
    ros.add_node(ControlNode, "control", namespace=NS, parameter_overrides=CALIBRATED_GAINS)
    bridge = ros.add_node(SimBridgeNode, "sim", parameter_overrides={
        "robots": [NS], "poses": [0.0, 0.0, 0.0], "ball": [3.0, 3.0], "camera_size": 48,
        "camera_rate": 30.0, "referee": False, "markers_rate": 10.0, "publish_pose": True,
        "start_settle": 1.5, "lockstep_timeout": 0.5, "seed": 4})
    return bridge, truth


def _stop(proc: subprocess.Popen[bytes], sig: int) -> int:
    proc.send_signal(sig)
    return proc.wait(timeout=30)


def test_a_recorded_run_reads_back_in_rosbags_and_mcap_ros2(ros: RosHarness,
                                                            tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosReliability

    path = tmp_path / "run.mcap"
    publish_goal(ros)
    proc = start_recorder(ros, path, metadata_json=json.dumps({"seed": 4, "run": "test"}))
    try:
        bridge, truth = run_robot(ros)
        ros.spin_until(lambda: bridge.lockstep.time >= 1.5, timeout=120.0, what="1.5 s sim",
                       status=lambda: f"at {bridge.lockstep.time:.2f} s")
        ros.remove_node(bridge)  # no more ticks; what is on its way reaches the recorder
        ros.spin_for(1.0)
        seen = [m.tick for m in truth.messages]
    finally:
        code = _stop(proc, signal.SIGINT)
    assert code == 0, path.with_suffix(".log").read_text()

    info = mcap_io.read_info(path)
    assert info.complete and not info.warnings
    topics = {t.topic: t for t in info.topics}
    for topic in ("/clock", "/sim/ground_truth", "/sim/markers", f"{NS}/joint_states",
                  f"{NS}/image", f"{NS}/odom", f"{NS}/pose", f"{NS}/motor_voltages",
                  f"{NS}/motion_goal", f"{NS}/motion_status", "/diagnostics"):
        assert topics.get(topic) is not None and topics[topic].count > 0, (topic, topics.keys())
    assert topics[f"{NS}/motion_goal"].count == 1  # latched before the recorder started
    assert info.metadata["omni_soccer"]["seed"] == "4"
    assert info.metadata["omni_soccer"]["git_revision"] not in ("", "unknown")

    # every message deserialised by rosbags, whose QoS reading agrees with the presets
    counts: dict[str, int] = {}
    ticks = []
    with AnyReader([path]) as reader:
        for conn in reader.connections:
            profile = conn.ext.offered_qos_profiles[0]  # type: ignore[union-attr]
            assert profile.reliability == QosReliability.RELIABLE, conn.topic
            if conn.topic in (f"{NS}/motion_goal", "/sim/markers"):
                assert profile.durability == QosDurability.TRANSIENT_LOCAL, conn.topic
        for conn, _t, raw in reader.messages():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/sim/ground_truth":
                ticks.append(msg.tick)
    assert counts == {t: i.count for t, i in topics.items() if i.count}
    # lockstep: the recorder was up before tick 0 and lost no tick
    assert ticks == list(range(len(ticks))), ticks[:10]
    # every tick but perhaps the last: removing the bridge destroys its writer at once, and DDS
    # drops a sample another process has not yet acknowledged (seen once: 150 of 151)
    assert len(ticks) >= len(seen) - 1, (len(ticks), len(seen))

    with open(path, "rb") as f:
        decoded = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()])
                      .iter_decoded_messages())
    assert decoded == info.message_count

    # publish time is the header stamp, log time the reception
    for m in mcap_io.read_messages(path, [f"{NS}/joint_states"]):
        assert m.publish_time == mcap_io.header_stamp_ns(m.data)
        assert abs(m.log_time - time.time_ns()) < 3600e9


def test_after_sigkill_the_complete_chunks_read_back(ros: RosHarness, tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path = tmp_path / "killed.mcap"
    publish_goal(ros)
    proc = start_recorder(ros, path)
    received: list[tuple[float, int]] = []

    def on_truth(m: GroundTruth) -> None:
        received.append((time.monotonic(), m.tick))

    ros.io.create_subscription(GroundTruth, "/sim/ground_truth", on_truth, qos.STREAM)
    try:
        bridge, _truth = run_robot(ros)
        ros.spin_until(lambda: bridge.lockstep.time >= 0.3, timeout=120.0, what="0.3 s sim")
        ros.spin_for(5.0)
        killed_at = time.monotonic()
        proc.kill()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    info = mcap_io.read_info(path)
    assert not info.complete
    assert any("does not end with the MCAP magic" in w for w in info.warnings), info.warnings
    warnings: list[str] = []
    msgs = list(mcap_io.read_messages(path, warnings=warnings))
    assert len(msgs) == info.message_count > 0
    # all decodable, by rosbags with the definitions from the file alone
    store = get_typestore(Stores.EMPTY)
    with open(path, "rb") as f:
        from mcap.records import Schema
        from mcap.stream_reader import StreamReader

        schemas = {}
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.name] = record.data.decode()
        except Exception:  # the cut tail
            pass
    for name, text in schemas.items():
        sections = text.split("\n" + "=" * 80 + "\n")
        types = get_types_from_msg(sections[0], name)
        for section in sections[1:]:
            header, _, body = section.partition("\n")
            types.update(get_types_from_msg(body, header[5:]))
        store.register(types)
    ticks = []
    for m in msgs:
        msg: Any = store.deserialize_cdr(m.data, m.type)
        if m.topic == "/sim/ground_truth":
            ticks.append(msg.tick)
    assert ticks == list(range(len(ticks)))
    # everything received more than 3 s before the kill is there (flush_period 1 s)
    old = [tick for t, tick in received if t < killed_at - 3.0]
    assert old and max(old) < len(ticks), (len(old), len(ticks), len(received))
    assert len(ticks) >= 0.5 * len(received)


def test_a_bad_parameter_is_refused_with_a_clear_error(tmp_path: Path, ros: RosHarness) -> None:
    for params, text in (({"compression": "gzip"}, "compression"),
                         ({"exclude": ["(unclosed"]}, "not a regular expression"),
                         ({"metadata_json": "[1, 2]"}, "a JSON object")):
        proc = subprocess.run(recorder_command(tmp_path / "x.mcap", **params), env=ros.env(),
                              cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert text in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_the_looks_at_the_graph_slow_down_while_nothing_is_new(ros: RosHarness,
                                                               tmp_path: Path) -> None:
    from std_msgs.msg import String

    from omni_bringup.recorder import LOOK_BACKOFF, RecorderNode

    base = 0.05
    rec = ros.add_node(RecorderNode, "recorder", parameter_overrides={
        "path": str(tmp_path / "looks.mcap"), "discovery_period": base, "tap": False})
    seen: list[float] = []

    def backed_off() -> bool:
        seen.append(rec.look_period)
        return rec.look_period == LOOK_BACKOFF * base

    ros.spin_until(backed_off, timeout=20.0, what="the looks backed off to their longest period")
    assert seen[0] <= 2 * base  # from discovery_period, doubling (never past the cap)
    assert all(b in (a, 2 * a, LOOK_BACKOFF * base) for a, b in itertools.pairwise(seen))

    pub = ros.publisher(String, "/late_topic", qos.STATE)  # a new publisher joins
    ros.spin_until(lambda: "/late_topic" in rec.recorded, timeout=20.0,
                   what="the late topic recorded")
    assert rec.look_period == base  # the look that found it: back to discovery_period
    ros.wait_for_subscribers(pub)
    pub.publish(String(data="late"))
    ros.spin_for(1.0)  # the recorder takes in rounds (batch_period)
    ros.remove_node(rec)
    counts = {t.topic: t.count for t in mcap_io.read_info(tmp_path / "looks.mcap").topics}
    assert counts.get("/late_topic") == 1
