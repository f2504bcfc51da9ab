"""``omni-replay diff``: two recordings compared topic by topic, by decoded message and stamp."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from std_msgs.msg import UInt32

from omni_bringup import mcap_io, replay

QOS = mcap_io.qos_yaml([{"history": "keep_last", "depth": 10, "reliability": "reliable",
                         "durability": "volatile"}])


def _odometry(k: int, x: float | None = None) -> bytes:
    m = Odometry()
    m.header.stamp.nanosec = k * 10_000_000  # tick k of 100 Hz
    m.pose.pose.position.x = k * 0.01 if x is None else x
    return serialize_message(m)


def _write(path: Path, odom: list[bytes], counts: list[int], *, shift: int = 0,
           extra: str | None = None) -> Path:
    """A recording of ``odom`` (stamped) and ``counts`` (unstamped UInt32) at log times
    shifted by ``shift`` ns, [and a topic ``extra`` only this one has]."""
    writer = mcap_io.McapWriter(path)
    o = writer.channel("/r1/odom", "nav_msgs/msg/Odometry", QOS)
    c = writer.channel("/r1/count", "std_msgs/msg/UInt32", QOS)
    t = 1_000_000_000 + shift
    for data in odom:
        t += 10_000_000
        writer.write(o, data, t)
    for n in counts:
        t += 1_000
        writer.write(c, serialize_message(UInt32(data=n)), t)
    if extra is not None:
        writer.write(writer.channel(extra, "std_msgs/msg/UInt32", QOS),
                     serialize_message(UInt32(data=1)), t + 1)
    writer.close()
    return path


def test_a_recording_is_the_same_as_itself_and_as_a_copy_recorded_at_other_times(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    odom = [_odometry(k) for k in range(50)]
    a = _write(tmp_path / "a.mcap", odom, [1, 2, 3])
    b = _write(tmp_path / "b.mcap", odom, [1, 2, 3], shift=123_456_789)  # log times differ
    assert replay.main(["diff", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "2 topics, 0 differ" in out and "/r1/odom: A 50, B 50, compared 50" in out


def test_the_earliest_divergence_is_named_with_its_sim_time_field_and_values(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    odom = [_odometry(k) for k in range(50)]
    a = _write(tmp_path / "a.mcap", odom, [1, 2, 3])
    parted = odom[:20] + [_odometry(k, x=-1.0) for k in range(20, 50)]
    b = _write(tmp_path / "b.mcap", parted, [1, 2, 4], extra="/only_in_b")
    diffs = {d.topic: d for d in replay.diff_recordings(str(a), str(b))}
    assert set(diffs) == {"/r1/odom", "/r1/count", "/only_in_b"}
    d = diffs["/r1/odom"]
    assert not d.same(1e-9) and d.compared == 50 and d.first_key == 200_000_000
    assert d.first_divergence == "message 20: pose.pose.position.x A 0.2, B -1.0"
    assert d.max_field == "pose.pose.position.x" and d.max_diff == pytest.approx(1.49)
    assert diffs["/r1/count"].first_divergence == "message 2: data A 3, B 4"
    assert diffs["/r1/count"].first_key is None  # an index, not a time
    assert (diffs["/only_in_b"].recorded, diffs["/only_in_b"].rerun) == (0, 1)
    assert replay.main(["diff", str(a), str(b), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert not report["same"] and report["first"] == "/r1/odom"
    # a within-tolerance difference is the same
    assert replay.main(["diff", str(a), str(b), "--topics", "/r1/odom", "--tolerance",
                        "2.0"]) == 0
    assert "1 topics, 0 differ" in capsys.readouterr().out


def test_a_tick_only_one_run_has_is_where_they_part(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    odom = [_odometry(k) for k in range(50)]
    a = _write(tmp_path / "a.mcap", odom, [])
    b = _write(tmp_path / "b.mcap", odom[:30] + odom[31:], [])  # tick 30 missing in B
    assert replay.main(["diff", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "the runs part at 0.300 s on /r1/odom" in out
    assert "1 A and 0 B messages have no counterpart with the same stamp" in out


def test_a_file_that_is_no_recording_is_a_one_line_error(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = _write(tmp_path / "a.mcap", [_odometry(0)], [])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert replay.main(["diff", str(a), str(junk)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("omni-replay: error:") and "Traceback" not in err


def test_equal_bytes_are_not_decoded_and_other_padding_is_no_difference(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rclpy.serialization
    from omni_msgs.msg import MotionStatus

    from omni_runtime import cdr

    decoded: list[type] = []
    real = rclpy.serialization.deserialize_message

    def counting(data: bytes, cls: type) -> object:
        decoded.append(cls)
        return real(data, cls)

    monkeypatch.setattr(rclpy.serialization, "deserialize_message", counting)
    odom = [_odometry(k) for k in range(20)]
    a = _write(tmp_path / "a.mcap", odom, [1, 2])
    b = _write(tmp_path / "b.mcap", odom, [1, 2], shift=5)
    assert all(d.same(0.0) for d in replay.diff_recordings(str(a), str(b)))
    assert decoded == []  # the same bytes on both topics: nothing decoded

    # the same values with other padding bytes (rclpy leaves them as memory was): decoded, same
    status = MotionStatus(goal_id=3, status=2, distance_to_goal=1.5)
    status.header.frame_id = "f"
    zeros = cdr.serialize(status)
    assert zeros[25:28] == b"\0\0\0"  # the padding between status (u8) and distance (f64)
    junk = zeros[:25] + b"\xaa\xbb\xcc" + zeros[28:]
    files = []
    for name, data in (("c", zeros), ("d", junk)):
        writer = mcap_io.McapWriter(tmp_path / f"{name}.mcap")
        writer.write(writer.channel("/r1/motion_status", "omni_msgs/msg/MotionStatus", QOS),
                     data, 1_000)
        writer.close()
        files.append(str(tmp_path / f"{name}.mcap"))
    (d,) = replay.diff_recordings(files[0], files[1])
    assert d.same(0.0) and d.compared == 1
    assert decoded == [MotionStatus, MotionStatus]
