"""``omni-replay rerun``: a lockstep recording re-run through localization reproduces its poses.

The recording: a refereed one-robot game in lockstep for 2 s of sim time (pybullet bridge with
the omni-camera and the referee; vision, odometry, localization, control, kicker, Role Engine;
the team's world model; the robot as attacker), recorded by the recorder process with the run's
node specs as provenance (images left out: the re-run starts from the observations). rosbags and
mcap_ros2 deserialise every message of it. Then the test's nodes are gone and ``omni-replay rerun
--nodes localization,world_model`` runs fresh nodes on the recorded odometry, observations and
clock, the world model on what the new localization publishes.

Exact, not within a tolerance: in lockstep the localization node's output depends only on its
inputs (odometry and the observations of the same tick, fused in a fixed order whichever arrives
first; see omni_localization/node.py), and the world model's only on the local worlds of a tick;
the recorded CDR bytes are what they were given, and the re-run feeds them one at a time in the
recorded order, so every float comes out the same.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import GroundTruth, Role, RoleAssignment, RoleAssignmentEntry, RoleParameters
from rclpy.serialization import deserialize_message
from test_recorder import start_recorder

from omni_bringup import mcap_io
from omni_bringup.recorder import provenance
from omni_bringup.stack import robot_stack, sim_spec, team_stack
from omni_runtime import qos
from omni_runtime.process import load_class
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]
NS = "/cyan/r1"
START = (-2.0, -1.0, 0.3)


def _record(ros: RosHarness, path: Path, seconds: float) -> None:
    """A refereed one-robot game (the scenario tests' stack: referee, the robot's whole stack
    with kicker and Role Engine, the team's world model) with the robot as attacker."""
    specs = [sim_spec([NS], [START], 3, referee=True, referee_start="play", ball=[-0.5, 0.5],
                      markers_rate=0.0, lockstep_timeout=2.0, start_settle=2.0)]
    specs += robot_stack(NS, START, play=True)
    specs += team_stack("cyan", ["r1"], ai=False)
    roles = ros.publisher(RoleAssignment, "/cyan/role_assignment", qos.LATCHED)
    roles.publish(RoleAssignment(team="cyan", sequence=1, assignments=[RoleAssignmentEntry(
        robot="r1", role=Role(id=Role.ATTACKER), parameters=RoleParameters())]))
    proc = start_recorder(ros, path, exclude=[".*/image$"],
                          metadata_json=json.dumps(provenance(specs, seed=3)))
    try:
        # the robot's and the team's nodes first, and the bridge (whose first tick starts the
        # game) once the recorder subscribes to what they publish: on a loaded machine its
        # discovery can lag the bridge's start_settle
        nodes = [ros.add_node(load_class(s.cls), s.name, namespace=s.namespace,
                              parameter_overrides=s.parameters) for s in specs[1:]]
        outputs = sorted({p.topic_name for n in nodes for p in n.publishers}
                         - {"/rosout", "/parameter_events"})

        def unrecorded() -> list[str]:
            return [t for t in outputs if not any(
                i.node_name == "recorder" for i in ros.io.get_subscriptions_info_by_topic(t))]

        ros.spin_until(lambda: not unrecorded(), timeout=60.0, what="the recorder to subscribe",
                       status=lambda: f"not yet: {unrecorded()}")
        sim = ros.add_node(load_class(specs[0].cls), specs[0].name,
                           parameter_overrides=specs[0].parameters)
        nodes.append(sim)
        ros.spin_until(lambda: sim.lockstep.time >= seconds, timeout=180.0,
                       what=f"{seconds} s of sim time",
                       status=lambda: f"at {sim.lockstep.time:.2f} s")
        for node in nodes:  # from now on the re-run's nodes are the only ones
            ros.remove_node(node)
        ros.io.destroy_publisher(roles)
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0, path.with_suffix(".log").read_text()


def _read_everything(path: Path, info: mcap_io.Info) -> None:
    """Every message deserialised by rosbags and by mcap_ros2, from the file's definitions."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        n = sum(1 for conn, _t, raw in reader.messages()
                if reader.deserialize(raw, conn.msgtype) is not None)
    assert n == info.message_count
    with open(path, "rb") as f:
        n = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages())
    assert n == info.message_count


def _rerun(ros: RosHarness, path: Path, *args: str) -> tuple[int, dict[str, Any], str]:
    proc = subprocess.run([sys.executable, "-m", "omni_bringup.replay", "rerun", str(path),
                           "--json", *args], env=ros.env(), cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode, json.loads(proc.stdout) if proc.stdout.strip() else {}, proc.stderr


def test_rerunning_localization_reproduces_the_recorded_poses(ros: RosHarness,
                                                              tmp_path: Path) -> None:
    path = tmp_path / "line.mcap"
    _record(ros, path, 2.0)
    info = mcap_io.read_info(path)
    topics = {t.topic: t.count for t in info.topics}
    assert topics[f"{NS}/pose"] > 150 and topics[f"{NS}/observations"] > 40, topics
    assert f"{NS}/image" not in topics  # excluded
    first = next(mcap_io.read_messages(path, ["/sim/ground_truth"]))
    assert deserialize_message(first.data, GroundTruth).tick == 0  # recorded from the start
    assert topics[f"{NS}/odom"] == topics[f"{NS}/pose"] == topics["/clock"] - 1, topics
    assert topics["/referee/state"] > 0 and topics["/cyan/team_world_model"] > 0, topics
    _read_everything(path, info)

    code, report, err = _rerun(ros, path, "--nodes", "localization,world_model")
    assert code == 0, (report, err)
    assert report["same"] and report["nodes"] == [f"{NS}/localization", "/cyan/world_model"]
    assert report["step_timeouts"] == 0
    by_topic = {d["topic"]: d for d in report["topics"]}
    for topic in (f"{NS}/pose", f"{NS}/local_world", "/cyan/team_world_model"):
        d = by_topic[topic]
        assert d["recorded"] == d["rerun"] == d["compared"] == topics[topic], d
        assert d["max_diff"] == 0.0 and not d["first_divergence"], d

    # the outputs beside the recorded messages, in a file that reads back whole
    out = Path(report["file"])
    info = mcap_io.read_info(out)
    assert info.complete and not info.warnings
    counts = {t.topic: t.count for t in info.topics}
    assert counts[f"/rerun{NS}/pose"] == topics[f"{NS}/pose"]
    assert all(counts[t] == n for t, n in topics.items())
    # equal messages (not bytes: rclpy's serialisation leaves padding that Fast DDS zeroes)
    recorded = [deserialize_message(m.data, PoseWithCovarianceStamped)
                for m in mcap_io.read_messages(path, [f"{NS}/pose"])]
    rerun = [deserialize_message(m.data, PoseWithCovarianceStamped)
             for m in mcap_io.read_messages(out, [f"/rerun{NS}/pose"])]
    assert rerun == recorded

    # changed parameters are a different run, and the report says where it departs
    code, report, err = _rerun(ros, path, "--nodes", "localization", "--out",
                               str(tmp_path / "eq41.mcap"), "--set",
                               "localization.fusion=eq41")
    assert code == 1, (report, err)
    d = {d["topic"]: d for d in report["topics"]}[f"{NS}/pose"]
    assert d["recorded"] == d["rerun"] and d["max_diff"] > 0.0
    assert d["first_divergence"].startswith("message ")


def test_rerun_refuses_unknown_nodes_and_a_file_without_them(ros: RosHarness,
                                                             tmp_path: Path) -> None:
    empty = tmp_path / "empty.mcap"
    writer = mcap_io.McapWriter(empty)
    writer.close()
    for args, text in ((["--nodes", "teleporter"], "unknown node 'teleporter'"),
                       (["--nodes", "localization"], "give --namespace"),
                       (["--nodes", "localization", "--namespace", NS, "--set", "fusion"],
                        "--set takes NODE.PARAM=VALUE")):
        code, _report, err = _rerun(ros, empty, *args)
        assert code == 2 and text in err, err
