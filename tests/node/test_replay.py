"""``omni-replay play`` in its own process: a subscriber gets the recorded CDR bytes, in order.

The recording is made by the recorder process from messages the test publishes at about 100 Hz
for 2 s (joint states, odometry, a latched referee state at the start only), without a
``/clock``, so the player makes one from the log time. (The bytes must be what DDS delivers:
rclpy's own serialisation leaves padding bytes that Fast DDS zeroes on the way.)
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

from nav_msgs.msg import Odometry
from omni_msgs.msg import RefereeState
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from test_recorder import start_recorder

from omni_bringup import mcap_io
from omni_runtime import qos
from omni_runtime.node import sec_to_stamp, stamp_to_sec
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]
TOPICS = {"/cyan/r1/joint_states": (JointState, qos.SENSOR),
          "/cyan/r1/odom": (Odometry, qos.SENSOR), "/referee/state": (RefereeState, qos.LATCHED)}


def _record(ros: RosHarness, path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """About 2 s of joint states and odometry at 100 Hz and one latched referee state,
    recorded; the recorded (log time, CDR) per topic."""
    pubs = {t: ros.publisher(c, t, q) for t, (c, q) in TOPICS.items()}
    pubs["/referee/state"].publish(RefereeState(score_cyan=2, score_magenta=1))
    proc = start_recorder(ros, path, topics=list(TOPICS))
    for pub in pubs.values():
        ros.wait_for_subscribers(pub, timeout=30.0)
    ros.spin_for(0.5)
    for k in range(200):
        js = JointState(name=["a", "b", "c"], position=[k * 0.01, -k * 0.02, math.sin(k)])
        js.header.stamp = sec_to_stamp(k * 0.01)
        pubs["/cyan/r1/joint_states"].publish(js)
        odom = Odometry()
        odom.header.stamp = js.header.stamp
        odom.pose.pose.position.x = k * 0.005
        pubs["/cyan/r1/odom"].publish(odom)
        time.sleep(0.01)
    ros.spin_for(0.5)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 0
    for pub in pubs.values():  # the player's are the only publishers from now on
        ros.io.destroy_publisher(pub)
    out: dict[str, list[tuple[int, bytes]]] = {t: [] for t in TOPICS}
    for m in mcap_io.read_messages(path):
        out[m.topic].append((m.log_time, m.data))
    assert [len(v) for v in out.values()] == [200, 200, 1]
    return out


def _subscribe(ros: RosHarness, got: dict[str, list[bytes]]) -> None:
    for topic, (cls, profile) in TOPICS.items():
        got[topic] = []
        deep = profile.durability == qos.LATCHED.durability
        ros.io.create_subscription(cls, topic, got[topic].append,
                                   profile if deep else qos.STREAM, raw=True)


def _play(ros: RosHarness, path: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "omni_bringup.replay", "play", str(path),
                             "--delay", "20", *args], env=ros.env(), cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_play_republishes_the_same_bytes_in_order_with_a_clock(ros: RosHarness,
                                                               tmp_path: Path) -> None:
    path = tmp_path / "rec.mcap"
    recorded = _record(ros, path)
    got: dict[str, list[bytes]] = {}
    _subscribe(ros, got)
    clock = ros.subscribe(Clock, "/clock", qos.SENSOR)
    proc = _play(ros, path, "--rate", "4")
    ros.spin_until(lambda: proc.poll() is not None, timeout=120.0, what="the player to finish")
    ros.spin_for(0.5)
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "played 401 messages on 3 topics" in out
    for topic, msgs in recorded.items():
        assert got[topic] == [data for _t, data in msgs], topic
    # a /clock made from the log time, inside the recorded span, never going back
    times = [stamp_to_sec(m.clock) for m in clock.messages]
    first = recorded["/referee/state"][0][0] * 1e-9
    last = recorded["/cyan/r1/odom"][-1][0] * 1e-9
    assert len(times) > 10
    assert times == sorted(times)
    assert first - 1e-3 <= times[0] and times[-1] <= last + 1e-3


def test_start_stop_topics_and_loop_keep_the_latched_state(ros: RosHarness,
                                                          tmp_path: Path) -> None:
    path = tmp_path / "rec.mcap"
    recorded = _record(ros, path)
    t0 = mcap_io.read_info(path).start_ns
    got: dict[str, list[bytes]] = {}
    _subscribe(ros, got)
    # the referee state came first; the window starts 1.0 s later
    start = (recorded["/cyan/r1/joint_states"][0][0] - t0) * 1e-9 + 1.0
    proc = _play(ros, path, "--start", f"{start:.6f}", "--stop", f"{start + 0.5:.6f}",
                 "--topics", "/cyan/r1/joint_states", "/referee/state", "--loop", "--rate", "2")
    lo, hi = t0 + round(start * 1e9), t0 + round((start + 0.5) * 1e9)
    window = [data for t, data in recorded["/cyan/r1/joint_states"] if lo <= t < hi]
    assert len(window) > 10
    ros.spin_until(lambda: len(got["/cyan/r1/joint_states"]) >= 2 * len(window),
                   timeout=120.0, what="the window played twice",
                   status=lambda: f"{len(got['/cyan/r1/joint_states'])} joint states")
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert got["/cyan/r1/joint_states"][:2 * len(window)] == window + window
    assert got["/cyan/r1/odom"] == []
    # recorded before --start, yet a late start still gets it, latched
    assert got["/referee/state"][0] == recorded["/referee/state"][0][1]


def test_play_of_a_cut_recording_plays_what_is_complete_with_a_warning(
        ros: RosHarness, tmp_path: Path) -> None:
    path = tmp_path / "rec.mcap"
    recorded = _record(ros, path)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[:len(data) // 2])  # inside a chunk, or between two
    info = mcap_io.read_info(cut)
    assert not info.complete and 0 < info.message_count < 401
    got: dict[str, list[bytes]] = {}
    _subscribe(ros, got)
    proc = _play(ros, cut, "--rate", "4")
    ros.spin_until(lambda: proc.poll() is not None, timeout=120.0, what="the player to finish")
    ros.spin_for(0.5)
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "warning:" in err and "read by a scan" in err, err
    assert f"played {info.message_count} messages" in out
    for topic, msgs in recorded.items():  # a prefix of each topic, in order
        n = len(got[topic])
        assert got[topic] == [d for _t, d in msgs[:n]], topic
    assert sum(len(v) for v in got.values()) == info.message_count


def test_play_refuses_a_bad_file_and_a_bad_rate(ros: RosHarness, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCA")
    proc = subprocess.run([sys.executable, "-m", "omni_bringup.replay", "play", str(bad)],
                          env=ros.env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "truncated inside the MCAP header" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "omni_bringup.replay", "play", str(bad),
                           "--rate", "0"], env=ros.env(), cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "--rate must be a positive number" in proc.stderr
