"""Taps (omni_runtime.tap): the recorder takes a process's topics from the process's batches.

The process (tap_source.py, run by ``run_nodes``) publishes a counter and its in-process echo,
and latches a value; the recorder is ``omni-node recorder`` in its own process, as in a match.
"""

from __future__ import annotations

import itertools
import json
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from omni_msgs.msg import TapBatch, TapRequest
from rclpy.serialization import deserialize_message
from std_msgs.msg import String, UInt32

from omni_bringup import mcap_io
from omni_bringup.recorder import recorder_command
from omni_runtime import qos, tap
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]
SOURCE = Path(__file__).with_name("tap_source.py")
TOPICS = ["/tap/count", "/tap/echo", "/tap/latched"]


def _recorder(ros: RosHarness, path: Path, **params: Any) -> tuple[subprocess.Popen[bytes], Any]:
    log = open(path.with_suffix(".log"), "wb")  # noqa: SIM115 (the process owns it)
    params.setdefault("topics", TOPICS)
    proc = subprocess.Popen(recorder_command(path, **params), env=ros.env(),
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    diag = ros.subscribe(DiagnosticArray, "/diagnostics", qos.STATE)
    diag.wait(lambda m: any(s.name == "/recorder" for s in m.status), timeout=60.0,
              what="the recorder's diagnostics")
    return proc, diag


def _recorder_values(diag: Any) -> dict[str, str]:
    for msg in reversed(diag.messages):
        for status in msg.status:
            if status.name == "/recorder":
                return {v.key: v.value for v in status.values}
    return {}


def _stop(proc: subprocess.Popen[bytes]) -> int:
    proc.send_signal(signal.SIGINT)
    return proc.wait(timeout=30)


def _end(proc: subprocess.Popen[bytes]) -> None:
    """Whatever happened: the process is gone."""
    if proc.poll() is None:
        proc.kill()
        proc.wait(timeout=30)


def _values(path: Path, topic: str) -> list[mcap_io.RecordedMessage]:
    return [m for m in mcap_io.read_messages(path, [topic])]


def test_the_recorder_takes_a_process_s_topics_from_its_tap(ros: RosHarness,
                                                           tmp_path: Path) -> None:
    path = tmp_path / "tap.mcap"
    recorder, diag = _recorder(ros, path)
    report = ros.subscribe(String, "/tap/report", qos.LATCHED)
    batches = ros.subscribe(TapBatch, tap.BATCH_TOPIC, tap.BATCH_QOS)
    source = subprocess.Popen([sys.executable, str(SOURCE)], env=ros.env())
    try:
        # a batch that does not add up is refused, and changes nothing in the file
        forged = ros.publisher(TapBatch, tap.BATCH_TOPIC, tap.BATCH_QOS)
        ros.wait_for_subscribers(forged, timeout=20.0)
        forged.publish(TapBatch(source="forged/1", seq=1, topics=["/tap/count"],
                                log_times=[1], sequences=[1], sizes=[5], data=b"abc"))
        got = report.wait(lambda m: True, what="the echo's report", timeout=60.0)
        # the recorder is no subscriber of the tapped topics: the echo (in-process) is the
        # only one of /tap/count, and /tap/echo has none
        assert ros.io.count_subscribers("/tap/count") == 1
        assert ros.io.count_subscribers("/tap/echo") == 0
        assert ros.io.count_subscribers("/tap/latched") == 1  # the recorder's
        assert _stop(source) == 0
        ros.spin_for(1.5)  # its last batch, and a diagnostics round of the recorder
        values = _recorder_values(diag)
    finally:
        _end(source)
        assert _stop(recorder) == 0
    data = json.loads(got.data)
    assert data["got"] == list(range(1, 301))
    # the source's process runs a round every 10 ms: its batches go out every tap.PERIOD at the
    # end of one (the tap's own timer would send one every tap.IDLE_PERIOD)
    counting = [b for b in batches.messages
                if "/tap/count" in b.topics and b.source != "forged/1"]
    spans = [(b.log_times[-1] - b.log_times[0]) * 1e-9 for b in counting]
    # over the time the batches this test got cover (it may miss the first ones: it matched
    # the source's batch writer while the source was already counting)
    covered = (max(b.log_times[-1] for b in counting)
               - min(b.log_times[0] for b in counting)) * 1e-9
    assert len(spans) >= 0.6 * covered / tap.PERIOD, f"{len(spans)} batches for {covered} s"
    assert statistics.median(spans) < 0.5 * tap.IDLE_PERIOD, spans  # a starved round aside
    assert data["wanted"] == ["/tap/count", "/tap/echo"]
    # every batch says what the tap has cost its process so far; the file, what it all cost
    cpu = [b.cpu_ns for b in batches.messages if b.source != "forged/1"]
    assert cpu[-1] > 0 and all(a <= b for a, b in itertools.pairwise(cpu)), cpu
    cost = mcap_io.read_info(path).metadata[mcap_io.COST_METADATA_NAME]
    assert float(cost["taps_cpu_s"]) >= cpu[-1] * 1e-9 - 1e-3 > 0.0  # its last batch's
    assert cost["tap_sources"] == "1"  # the forged batch was refused: no source
    assert float(cost["recorder_process_cpu_s"]) > 0.0 and float(cost["wall_s"]) > 3.0
    assert float(values["taps CPU s"]) > 0.0
    assert values["topics from taps"] == "2"
    assert int(values["refused batches"]) >= 1
    for topic in ("/tap/count", "/tap/echo"):
        recorded = _values(path, topic)
        assert [deserialize_message(m.data, UInt32).data for m in recorded] == \
            list(range(1, 301)), topic
        assert all(a.log_time <= b.log_time for a, b in itertools.pairwise(recorded))
        assert recorded[0].qos and recorded[0].qos[0]["reliability"] == "reliable"
    kept = _values(path, "/tap/latched")
    assert [deserialize_message(m.data, String).data for m in kept] == ["kept"]
    # rosbags, an independent reader, deserialises every message
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        n = sum(1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype))
    assert n == 601


def test_a_publisher_no_tap_serves_moves_the_topic_to_a_subscription(
        ros: RosHarness, tmp_path: Path) -> None:
    path = tmp_path / "mixed.mcap"
    recorder, _ = _recorder(ros, path)
    report = ros.subscribe(String, "/tap/report", qos.LATCHED)
    source = subprocess.Popen([sys.executable, str(SOURCE)], env=ros.env())
    try:
        own = ros.publisher(UInt32, "/tap/count", qos.STREAM)
        # the recorder subscribes once it sees this publisher (its next discovery)
        ros.spin_until(lambda: ros.io.count_subscribers("/tap/count") == 2, timeout=30.0)
        ros.spin_for(0.5)  # and has matched us
        for k in range(1001, 1051):
            own.publish(UInt32(data=k))
            ros.spin_for(0.01)
        report.wait(lambda m: True, what="the echo's report", timeout=60.0)
        assert _stop(source) == 0
        ros.spin_for(0.5)
    finally:
        _end(source)
        assert _stop(recorder) == 0
    got = [deserialize_message(m.data, UInt32).data for m in _values(path, "/tap/count")]
    assert [v for v in got if v > 1000] == list(range(1001, 1051))  # all of ours
    mine = [v for v in got if v <= 300]
    assert len(mine) == len(set(mine)), "a message recorded twice"
    assert mine == sorted(mine) and mine[-1] == 300


def test_diagnostics_come_from_the_taps_and_the_recorder_writes_its_own(
        ros: RosHarness, tmp_path: Path) -> None:
    """Every node reports on /diagnostics; the recorder, whose process has no tap, is one of
    its publishers, and still the topic is taken from the taps: the recorder writes its own
    status into the file itself, so it subscribes to none of it."""
    path = tmp_path / "diagnostics.mcap"
    recorder, diag = _recorder(ros, path, topics=[*TOPICS, "/diagnostics"])
    report = ros.subscribe(String, "/tap/report", qos.LATCHED)
    source = subprocess.Popen([sys.executable, str(SOURCE)], env=ros.env())
    try:
        report.wait(lambda m: True, what="the echo's report", timeout=60.0)
        assert ros.io.count_subscribers("/diagnostics") == 1  # this test's, not the recorder's
        ros.spin_for(1.5)  # a diagnostics round of the recorder after the source's tapping
        values = _recorder_values(diag)
        assert _stop(source) == 0
    finally:
        _end(source)
        assert _stop(recorder) == 0
    assert values["topics from taps"] == "3"
    names = [s.name for m in _values(path, "/diagnostics")
             for s in deserialize_message(m.data, DiagnosticArray).status]
    assert {"/source", "/echo", "/recorder"} <= set(names), set(names)
    # the recorder's own status goes on reaching the readers it has
    assert any(s.name == "/recorder" for m in diag.messages for s in m.status)


def test_a_process_that_stops_right_after_a_batch_loses_nothing(
        ros: RosHarness, tmp_path: Path) -> None:
    """A stop with nothing left to send, just after a round sent a batch: the file has every
    message. (Tap.close waits for the recorder's acknowledgement of what was sent; on this
    machine the test passed without that wait too, so it checks the outcome, not the wait.)"""
    path = tmp_path / "stopped.mcap"
    recorder, _ = _recorder(ros, path, topics=[*TOPICS, "/tap/last"])
    source = subprocess.Popen([sys.executable, str(SOURCE), "--stop-after-batch"],
                              env=ros.env())
    try:
        assert source.wait(timeout=60) == 0
        ros.spin_for(1.0)  # a round or more of the recorder
    finally:
        _end(source)
        assert _stop(recorder) == 0
    for topic in ("/tap/count", "/tap/echo"):
        got = [deserialize_message(m.data, UInt32).data for m in _values(path, topic)]
        assert got == list(range(1, 301)), (topic, len(got), got[-3:])
    assert [deserialize_message(m.data, UInt32).data for m in _values(path, "/tap/last")] == [300]


def _trigger(ros: RosHarness, service: str) -> Any:
    from std_srvs.srv import Trigger

    client = ros.io.create_client(Trigger, service)
    ros.spin_until(lambda: client.service_is_ready(), timeout=30.0, what=service)
    future = client.call_async(Trigger.Request())
    ros.spin_until(future.done, timeout=30.0, what=f"{service}'s answer")
    return future.result()


def test_a_paused_recorder_writes_nothing_of_the_pause_from_taps_or_subscriptions(
        ros: RosHarness, tmp_path: Path) -> None:
    """``start_paused``, then ``~/resume``, ``~/pause`` while the source counts, ``~/resume``
    again: of the tapped counter the file has two unbroken runs with the pause's gap between
    them, of a subscribed topic only what was sent while recording; the file says when it was
    paused."""
    path = tmp_path / "paused.mcap"
    recorder, diag = _recorder(ros, path, topics=[*TOPICS, "/pause/direct"],
                               start_paused=True)
    direct = ros.publisher(UInt32, "/pause/direct", qos.STREAM)
    counted = ros.subscribe(UInt32, "/tap/count", qos.STREAM)
    report = ros.subscribe(String, "/tap/report", qos.LATCHED)
    # 600 at 100 Hz: room for four service calls on a loaded machine while it counts
    source = subprocess.Popen([sys.executable, str(SOURCE), "--count", "600"], env=ros.env())

    def send(values: range) -> None:
        for k in values:
            direct.publish(UInt32(data=k))
            ros.spin_for(0.01)

    try:
        ros.wait_for_subscribers(direct, timeout=30.0)  # the recorder's subscription
        ros.spin_for(0.5)
        send(range(1, 21))  # paused: not written
        first = _trigger(ros, "/recorder/resume")
        again = _trigger(ros, "/recorder/resume")
        send(range(101, 121))
        counted.wait(lambda m: m.data >= 20, timeout=60.0, what="the source's count to 20")
        paused = _trigger(ros, "/recorder/pause")
        send(range(201, 221))
        ros.spin_for(0.5)
        resumed = _trigger(ros, "/recorder/resume")
        report.wait(lambda m: True, what="the echo's report", timeout=60.0)
        assert _stop(source) == 0
        paused_again = _trigger(ros, "/recorder/pause")
        ros.spin_for(1.5)  # a diagnostics round while paused
        values = _recorder_values(diag)
    finally:
        _end(source)
        assert _stop(recorder) == 0
    assert (first.success, first.message) == (True, "recording")
    assert (again.success, again.message) == (False, "recording already")
    assert paused.success and resumed.success and paused_again.success
    assert values["paused"] == "yes"
    got = [deserialize_message(m.data, UInt32).data for m in _values(path, "/pause/direct")]
    assert got == list(range(101, 121))
    count = [deserialize_message(m.data, UInt32).data for m in _values(path, "/tap/count")]
    gaps = [(a, b) for a, b in itertools.pairwise(count) if b != a + 1]
    assert count[0] == 1 and count[-1] == 600 and len(gaps) == 1, (count[:3], gaps)
    assert gaps[0][0] >= 20, gaps  # recorded up to the pause
    record = mcap_io.read_info(path).metadata[mcap_io.PAUSES_METADATA_NAME]
    intervals = json.loads(record["intervals_ns"])
    assert record["pauses"] == "3" and len(intervals) == 3
    assert intervals[0][0] == 0 and intervals[-1][1] is None  # from the start; to the end
    assert float(record["paused_s"]) > 0.5
    # every written message's log time is outside the pauses
    for m in _values(path, "/tap/count") + _values(path, "/pause/direct"):
        assert not any(s <= m.log_time < (e or 1 << 63) for s, e in intervals), m.log_time


def test_a_process_discovered_during_a_look_is_still_taken_from_its_tap(
        ros: RosHarness, tmp_path: Path) -> None:
    """A look at the graph lists the processes with a tap first and reads each topic's
    publishers after: a process discovered in between shows its publishers but is not in the
    list. It is looked up again, not taken for a process without a tap (whose topics the
    recorder would subscribe to for good)."""
    from omni_bringup.recorder import RecorderNode

    source = subprocess.Popen([sys.executable, str(SOURCE)], env=ros.env())
    try:
        recorder = ros.add_node(RecorderNode, "recorder", parameter_overrides={
            "path": str(tmp_path / "look.mcap"), "topics": TOPICS})
        taps = recorder._taps
        assert taps is not None
        infos: list[Any] = []

        def decided() -> bool:
            """A look now takes the counter from the tap (until the graph has the source's
            node and its tap, and the tap's endpoints have come, it is undecided)."""
            infos[:] = recorder.get_publishers_info_by_topic("/tap/count")
            taps.new_look()
            return bool(infos) and taps._verdict("/tap/count", infos) is True

        ros.spin_until(decided, timeout=60.0, what="the counter taken from the source's tap")
        taps.new_look()
        taps._participants = set()  # the list as read before the source was discovered
        assert taps._verdict("/tap/count", infos) is True
        # the graph without the tap of a process whose tap spoke (one going away): undecided,
        # which keeps the topic from the taps
        participant = tap.participant_of(infos[0])
        taps._participants.discard(participant)
        taps._looked_up.add(participant)
        assert taps._verdict("/tap/count", infos) is None
        # a publisher of a process without a tap (this test's) is one still
        own = ros.publisher(UInt32, "/tap/count", qos.STREAM)
        ros.spin_until(lambda: recorder.count_publishers("/tap/count") == 2, timeout=30.0)
        taps.new_look()
        assert taps._verdict("/tap/count", recorder.get_publishers_info_by_topic("/tap/count")) \
            is False
        ros.io.destroy_publisher(own)
    finally:
        source.send_signal(signal.SIGINT)
        _end(source)


def test_a_late_renewal_drops_no_request_while_a_recorder_is_matched(ros: RosHarness) -> None:
    """A recorder's request not renewed for REQUEST_TIMEOUT lapses only once no recorder's
    batch reader is matched: a starved recorder (or process) is not a gone one. Before, the
    fault test lost a tick of the simulator's topics when the simulator stalled 2.1 s."""
    t = tap.Tap()
    t.attach(ros.io)
    t._on_request(TapRequest(recorder="late", topics=["/tap/late"]))
    assert t.wanted == {"/tap/late"}
    reader = ros.io.create_subscription(TapBatch, tap.BATCH_TOPIC, lambda _m: None,
                                        tap.BATCH_QOS)
    ros.spin_until(lambda: t._pub.get_subscription_count() == 1, timeout=30.0,
                   what="the batch reader matched")
    stale = time.monotonic() - 2 * tap.REQUEST_TIMEOUT
    t._requests["late"] = (stale, frozenset({"/tap/late"}))  # its renewals are late
    t._update_wanted()
    assert t.wanted == {"/tap/late"}, "a matched recorder's request lapsed"
    ros.io.destroy_subscription(reader)  # the recorder is gone
    ros.spin_until(lambda: t._pub.get_subscription_count() == 0, timeout=30.0,
                   what="the batch reader gone")
    t._update_wanted()
    assert t.wanted == frozenset()
