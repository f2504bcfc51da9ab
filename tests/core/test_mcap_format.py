"""The MCAP files of omni_bringup.mcap_io, read back by independent readers (no DDS).

Every omni_msgs type, tf2_msgs and the standard types the stack publishes are filled field by
field, serialised by rclpy (real CDR), written by :class:`McapWriter`, and read back by
``rosbags`` with a typestore that starts EMPTY and learns every type from the file's own
definitions, and by the ``mcap`` reader with the ``mcap_ros2`` decoder. A file cut at many
offsets gives a clear error or a partial read with a warning, from the API and the CLI.
"""

from __future__ import annotations

import io
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from omni_bringup import mcap_io
from omni_runtime.messages import fill_message, message_types

ROOT = Path(__file__).resolve().parents[2]


def _types() -> list[type]:
    import diagnostic_msgs.msg
    import geometry_msgs.msg
    import nav_msgs.msg
    import rosgraph_msgs.msg
    import sensor_msgs.msg
    import visualization_msgs.msg

    return [*message_types("omni_msgs"), *message_types("tf2_msgs"), nav_msgs.msg.Odometry,
            sensor_msgs.msg.Image, sensor_msgs.msg.JointState, rosgraph_msgs.msg.Clock,
            diagnostic_msgs.msg.DiagnosticArray, visualization_msgs.msg.MarkerArray,
            geometry_msgs.msg.PoseWithCovarianceStamped, geometry_msgs.msg.TwistStamped]


def _type_name(cls: type) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


LATCHED = {"history": "keep_last", "depth": 1, "reliability": "reliable",
           "durability": "transient_local"}
SENSOR = {"history": "keep_last", "depth": 5, "reliability": "best_effort",
          "durability": "volatile", "deadline": 2_500_000_000}


def _write(path: Path, per_type: int = 3, chunk_size: int = 16_000,
           compression: str = "zstd") -> tuple[dict[str, list[Any]], dict[str, list[bytes]]]:
    """Filled messages of every type, and the CDR bytes written, per topic."""
    rng = random.Random(7)
    sent: dict[str, list[Any]] = {}
    cdr: dict[str, list[bytes]] = {}
    writer = mcap_io.McapWriter(path, compression=compression, chunk_size=chunk_size)
    writer.add_metadata(mcap_io.METADATA_NAME, {"seed": "7", "git_revision": "abc"})
    t = 1_000_000_000
    for k, cls in enumerate(_types()):
        topic = f"/test/{cls.__name__}"
        cid = writer.channel(topic, _type_name(cls), mcap_io.qos_yaml([LATCHED if k % 2
                                                                       else SENSOR]))
        for _ in range(per_type):
            data = serialize_message(fill_message(cls, rng))
            # what the CDR carries (rclpy turns an int put in a byte field into another value)
            sent.setdefault(topic, []).append(deserialize_message(data, cls))
            cdr.setdefault(topic, []).append(data)
            t += 1_000_000
            writer.write(cid, data, t)
    writer.close()
    return sent, cdr


def _same(ros_msg: Any, other: Any, where: str = "") -> None:
    """An rclpy message and a rosbags (or mcap_ros2) one hold the same values, field by field."""
    if hasattr(ros_msg, "get_fields_and_field_types"):
        for name in ros_msg.get_fields_and_field_types():
            _same(getattr(ros_msg, name), getattr(other, name), f"{where}.{name}")
        return
    if isinstance(ros_msg, bytes) and isinstance(other, int):  # a byte field: rclpy b"N", 78
        # rosbags reads ``byte`` as int8 (ROS 1's meaning): b"\xc8" comes back as -56, same bits
        assert ros_msg == bytes([other & 0xFF]), where
        return
    if not isinstance(ros_msg, str) and hasattr(ros_msg, "__len__"):  # arrays, bytes
        mine, theirs = list(ros_msg), list(other)
        assert len(mine) == len(theirs), where
        for i, (a, b) in enumerate(zip(mine, theirs, strict=True)):
            _same(a, b, f"{where}[{i}]")
        return
    assert ros_msg == other, f"{where}: {ros_msg!r} != {other!r}"


def test_definitions_name_every_nested_type_once() -> None:
    text = mcap_io.message_definition("nav_msgs/msg/Odometry")
    nested = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert nested == ["std_msgs/Header", "builtin_interfaces/Time",
                      "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose",
                      "geometry_msgs/Point", "geometry_msgs/Quaternion",
                      "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
                      "geometry_msgs/Vector3"]
    assert text.startswith("# This represents an estimate of a position")
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert mcap_io.stamped_type(text)
    assert not mcap_io.stamped_type(mcap_io.message_definition("tf2_msgs/msg/TFMessage"))
    with pytest.raises(mcap_io.RecordingError, match="no definition of omni_msgs/msg/Nope"):
        mcap_io.message_definition("omni_msgs/msg/Nope")


def test_every_type_reads_back_in_rosbags_from_the_file_alone(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path = tmp_path / "all.mcap"
    sent, _cdr = _write(path)
    info = mcap_io.read_info(path)
    assert info.complete and not info.warnings
    assert info.profile == "ros2" and info.chunks > 1 and info.compression == {"zstd": info.chunks}
    assert {t.topic: t.count for t in info.topics} == {k: 3 for k in sent}
    assert info.metadata["omni_soccer"] == {"seed": "7", "git_revision": "abc"}
    # a typestore with nothing in it learns every type from the schemas of the file
    store = get_typestore(Stores.EMPTY)
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg"
        sections = schema.data.decode().split("\n" + "=" * 80 + "\n")
        types = get_types_from_msg(sections[0], schema.name)
        for section in sections[1:]:
            header, _, body = section.partition("\n")
            assert header.startswith("MSG: ")
            types.update(get_types_from_msg(body, header[5:]))
        store.register(types)
    got: dict[str, list[Any]] = {}
    for m in mcap_io.read_messages(path):
        got.setdefault(m.topic, []).append(store.deserialize_cdr(m.data, m.type))
    assert set(got) == set(sent)
    for topic, msgs in sent.items():
        for mine, theirs in zip(msgs, got[topic], strict=True):
            _same(mine, theirs, topic)


def test_rosbags_anyreader_and_mcap_ros2_read_every_message(tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability, QosReliability

    path = tmp_path / "all.mcap"
    sent, _cdr = _write(path, compression="lz4")
    n = 0
    with AnyReader([path]) as reader:
        for conn in reader.connections:
            qos = conn.ext.offered_qos_profiles[0]  # type: ignore[union-attr]
            latched = qos.durability == QosDurability.TRANSIENT_LOCAL
            assert qos.reliability == (QosReliability.RELIABLE if latched
                                       else QosReliability.BEST_EFFORT), conn.topic
            if not latched:
                assert (qos.deadline.sec, qos.deadline.nsec) == (2, 500_000_000)
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    assert n == sum(len(v) for v in sent.values())
    with open(path, "rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages())
    assert len(decoded) == n
    by_topic: dict[str, list[Any]] = {}
    for _s, channel, _m, msg in decoded:
        by_topic.setdefault(channel.topic, []).append(msg)
    for topic, msgs in sent.items():
        for mine, theirs in zip(msgs, by_topic[topic], strict=True):
            _same(mine, theirs, topic)


def test_publish_time_is_the_header_stamp_log_time_the_reception(tmp_path: Path) -> None:
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    path = tmp_path / "t.mcap"
    writer = mcap_io.McapWriter(path, compression="none")
    qos = mcap_io.qos_yaml([SENSOR])
    js = writer.channel("/js", "sensor_msgs/msg/JointState", qos)
    clock = writer.channel("/clock", "rosgraph_msgs/msg/Clock", qos)
    tf = writer.channel("/tf", "tf2_msgs/msg/TFMessage", qos)
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    writer.write(js, serialize_message(msg), 99_000_000_000)
    c = Clock()
    c.clock.sec = 3
    writer.write(clock, serialize_message(c), 99_000_000_001)
    writer.write(tf, serialize_message(TFMessage()), 99_000_000_002)
    writer.close()
    times = {m.topic: (m.log_time, m.publish_time) for m in mcap_io.read_messages(path)}
    assert times == {"/js": (99_000_000_000, 12_000_000_345),
                     "/clock": (99_000_000_001, 3_000_000_000),
                     "/tf": (99_000_000_002, 99_000_000_002)}


def _cut_points(data: bytes) -> dict[str, int]:
    """Offsets inside the magic, the header, the first and a middle chunk, the summary, the
    footer."""
    from mcap.records import Chunk, Footer
    from mcap.stream_reader import StreamReader

    starts: dict[str, list[int]] = {"chunk": [], "footer": [], "summary": []}
    stream = io.BytesIO(data)
    reader = StreamReader(stream, skip_magic=False, emit_chunks=True)
    last = 0
    for record in reader.records:
        if isinstance(record, Chunk):
            starts["chunk"].append(last)
        elif isinstance(record, Footer):
            starts["footer"].append(last)
        last = stream.tell()
    chunks = starts["chunk"]
    mid = chunks[len(chunks) // 2]
    return {"magic": 5, "header": 12, "first chunk": chunks[0] + 40,
            "middle chunk": mid + 50, "between chunks": mid,
            "summary": starts["footer"][0] - 200, "footer": starts["footer"][0] + 10,
            "closing magic": len(data) - 3}


def test_a_cut_file_gives_an_error_or_a_partial_read_with_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "all.mcap"
    sent, cdr = _write(path, per_type=6, chunk_size=8_000)
    total = sum(len(v) for v in sent.values())
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    seen = {}
    for where, offset in _cut_points(data).items():
        cut.write_bytes(data[:offset])
        if where in ("magic", "header"):
            with pytest.raises(mcap_io.RecordingError, match="truncated inside the MCAP header"):
                mcap_io.read_info(cut)
            with pytest.raises(mcap_io.RecordingError, match="truncated inside the MCAP header"):
                list(mcap_io.read_messages(cut))
            continue
        info = mcap_io.read_info(cut)
        warnings: list[str] = []
        msgs = list(mcap_io.read_messages(cut, warnings=warnings))
        assert not info.complete and info.warnings, where
        assert "does not end with the MCAP magic" in info.warnings[0]
        assert warnings == info.warnings
        assert len(msgs) == info.message_count == sum(t.count for t in info.topics)
        seen[where] = len(msgs)
        # what is read is intact and in log time order
        assert [m.log_time for m in msgs] == sorted(m.log_time for m in msgs)
        for m in msgs:
            assert m.data in cdr[m.topic], where
    assert seen["first chunk"] == 0
    assert 0 < seen["between chunks"] == seen["middle chunk"] < total
    assert seen["summary"] == seen["footer"] == seen["closing magic"] == total
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_bytes(b"PK\x03\x04 a zip file, not a recording")
    with pytest.raises(mcap_io.RecordingError, match="not an MCAP file"):
        mcap_io.read_info(not_mcap)
    with pytest.raises(mcap_io.RecordingError, match="cannot open"):
        mcap_io.read_info(tmp_path / "missing.mcap")


def test_a_scan_finds_channels_registered_chunks_before_their_messages(tmp_path: Path) -> None:
    """As the recorder writes: a topic is registered when discovered, its first message may come
    chunks later (and some topics never get one); a scan of a cut file must list them all and
    count what the complete chunks hold, whether it counts from the message indexes or not."""
    from std_msgs.msg import String

    path = tmp_path / "late.mcap"
    writer = mcap_io.McapWriter(path, chunk_size=2_000)
    qos = mcap_io.qos_yaml([LATCHED])
    early = writer.channel("/early", "std_msgs/msg/String", qos)
    silent = writer.channel("/silent", "std_msgs/msg/String", qos)
    assert silent != early
    busy = writer.channel("/busy", "std_msgs/msg/String", qos)
    t = 1_000_000_000
    for k in range(400):
        t += 1_000_000
        writer.write(busy, serialize_message(String(data=f"busy {k}")), t)
        if k >= 200 and k % 3 == 0:  # /early's messages only from the middle on
            writer.write(early, serialize_message(String(data=f"early {k}")), t)
    writer.close()
    data = path.read_bytes()
    whole = mcap_io.read_info(path)
    assert {t.topic: t.count for t in whole.topics} == {"/early": 67, "/silent": 0, "/busy": 400}
    cut = tmp_path / "cut.mcap"
    for fraction in (0.3, 0.55, 0.8, 0.97):
        cut.write_bytes(data[:int(len(data) * fraction)])
        info = mcap_io.read_info(cut)
        msgs = list(mcap_io.read_messages(cut))
        counts = {t.topic: t.count for t in info.topics}
        assert set(counts) == {"/early", "/silent", "/busy"}, (fraction, counts)
        assert counts["/busy"] == sum(m.topic == "/busy" for m in msgs), fraction
        assert counts["/early"] == sum(m.topic == "/early" for m in msgs), fraction
        assert info.message_count == len(msgs) > 0, fraction
        assert info.start_ns <= min(m.log_time for m in msgs)
        assert info.end_ns >= max(m.log_time for m in msgs)


def test_omni_replay_info_on_cut_files_exits_cleanly(tmp_path: Path) -> None:
    path = tmp_path / "all.mcap"
    sent, _cdr = _write(path, per_type=6, chunk_size=8_000)
    data = path.read_bytes()
    points = _cut_points(data)

    def info(p: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "omni_bringup.replay", "info", str(p)],
                              cwd=ROOT, capture_output=True, text=True, timeout=60)

    whole = info(path)
    assert whole.returncode == 0, whole.stderr
    assert "Messages:" in whole.stdout and f"{sum(len(v) for v in sent.values())}" in whole.stdout
    assert "/test/Odometry" in whole.stdout and "nav_msgs/msg/Odometry" in whole.stdout
    # each topic's QoS as its publisher offered it (written with a history here)
    assert "QoS: reliable, transient_local, keep_last 1" in whole.stdout
    assert "unknown" not in whole.stdout
    assert whole.stderr == ""
    offered = tmp_path / "offered.mcap"  # as the recorder writes what discovery reports
    writer = mcap_io.McapWriter(offered)
    writer.channel("/t", "std_msgs/msg/String", mcap_io.qos_yaml(
        [{"history": "unknown", "depth": 0, "reliability": "reliable",
          "durability": "volatile"}]))
    writer.add_metadata(mcap_io.COST_METADATA_NAME, {
        "recorder_process_cpu_s": "1.250", "taps_cpu_s": "0.500", "tap_sources": "3",
        "taps": "{}", "wall_s": "20.000"})
    writer.close()
    listed = info(offered)
    assert listed.stdout.rstrip().endswith("QoS: reliable, volatile"), listed.stdout
    assert ("Recording cost:    recorder process 1.250 CPU s, taps 0.500 CPU s in 3 "
            "processes, over 20.000 s of wall time") in listed.stdout
    assert "Recording cost" not in whole.stdout  # a file without it says nothing
    for where in ("header", "middle chunk", "footer"):
        cut = tmp_path / f"cut_{where.replace(' ', '_')}.mcap"
        cut.write_bytes(data[:points[where]])
        proc = info(cut)
        assert "Traceback" not in proc.stderr, proc.stderr
        if where == "header":
            assert proc.returncode == 1
            assert "truncated inside the MCAP header" in proc.stderr
        else:
            assert proc.returncode == 0, proc.stderr
            assert "warning:" in proc.stderr and "read by a scan" in proc.stderr
            assert "Messages:" in proc.stdout


def test_the_writers_indexes_and_summary_point_at_its_records(tmp_path: Path) -> None:
    """The records :class:`McapWriter` packs itself (chunks, message indexes, statistics, chunk
    indexes, summary offsets, the footer's CRC), checked byte for byte against the MCAP
    specification, chunks decompressed by the mcap library."""
    import struct
    import zlib

    import zstandard
    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    path = tmp_path / "all.mcap"
    sent, _cdr = _write(path, per_type=6, chunk_size=8_000)
    data = path.read_bytes()
    assert data.endswith(mcap_io.MAGIC)
    footer = len(data) - len(mcap_io.MAGIC) - 29
    opcode, length, start, offset_start, crc = struct.unpack_from("<BQQQI", data, footer)
    assert (opcode, length) == (0x02, 20)
    assert crc == zlib.crc32(data[start:footer + 25])
    groups = {}
    pos = offset_start
    while pos < footer:
        op, n, group_op, group_start, group_length = struct.unpack_from("<BQBQQ", data, pos)
        assert (op, n) == (0x0E, 17)
        groups[group_op] = (group_start, group_length)
        pos += 26
    for group_op, (group_start, group_length) in groups.items():
        pos = group_start
        while pos < group_start + group_length:  # every record of a group has its opcode
            op, n = struct.unpack_from("<BQ", data, pos)
            assert op == group_op
            pos += 9 + n
        assert pos == group_start + group_length
    assert set(groups) == {0x03, 0x04, 0x0B, 0x08, 0x0D}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert summary is not None and summary.statistics is not None
    counts: dict[int, int] = {}
    times = []
    for ci in summary.chunk_indexes:
        op, n = struct.unpack_from("<BQ", data, ci.chunk_start_offset)
        assert op == 0x06 and ci.chunk_length == 9 + n
        chunk = Chunk.read(ReadDataStream(io.BytesIO(
            data[ci.chunk_start_offset + 9:ci.chunk_start_offset + ci.chunk_length])))
        assert chunk.compression == ci.compression == "zstd"
        assert chunk.uncompressed_size == ci.uncompressed_size
        assert len(chunk.data) == ci.compressed_size
        records = breakup_chunk(chunk, validate_crc=True)
        messages = [r for r in records if isinstance(r, Message)]
        assert messages and len(messages) == len(records)
        assert chunk.message_start_time == ci.message_start_time == min(
            m.log_time for m in messages)
        assert chunk.message_end_time == ci.message_end_time == max(m.log_time for m in messages)
        body = zstandard.ZstdDecompressor().decompress(chunk.data,
                                                       max_output_size=chunk.uncompressed_size)
        assert chunk.uncompressed_crc == zlib.crc32(body) != 0
        indexed = 0
        end = ci.chunk_start_offset + ci.chunk_length
        assert min(ci.message_index_offsets.values()) == end
        total = 0
        for cid, at in ci.message_index_offsets.items():
            op, n, channel, nbytes = struct.unpack_from("<BQHI", data, at)
            assert (op, channel, n, nbytes % 16) == (0x07, cid, 6 + nbytes, 0)
            total += 9 + n
            entries = struct.unpack_from(f"<{nbytes // 8}Q", data, at + 15)
            for log_time, offset in zip(entries[0::2], entries[1::2], strict=True):
                op, _n, channel, _seq, t = struct.unpack_from("<BQHIQ", body, offset)
                assert (op, channel, t) == (0x05, cid, log_time)
                indexed += 1
            counts[cid] = counts.get(cid, 0) + nbytes // 16
        assert total == ci.message_index_length
        assert indexed == len(messages)  # every message of the chunk once
        times += [m.log_time for m in messages]
    stats = summary.statistics
    assert stats.chunk_count == len(summary.chunk_indexes) > 1
    assert stats.message_count == len(times) == sum(len(v) for v in sent.values())
    assert stats.channel_message_counts == counts
    assert (stats.message_start_time, stats.message_end_time) == (min(times), max(times))
    assert stats.schema_count == len(summary.schemas)
    assert stats.channel_count == len(summary.channels) == len(sent)
    assert stats.metadata_count == len(metadata) == 1


def test_a_flushed_chunk_reads_back_before_close_and_bad_writes_change_nothing(
        tmp_path: Path) -> None:
    from std_msgs.msg import String

    path = tmp_path / "open.mcap"
    writer = mcap_io.McapWriter(path, chunk_size=1 << 20, flush_period=60.0)
    cid = writer.channel("/s", "std_msgs/msg/String", mcap_io.qos_yaml([LATCHED]))
    for k in range(10):
        writer.write(cid, serialize_message(String(data=f"m{k}")), 1_000 + k)
    with pytest.raises(mcap_io.RecordingError, match="channel 7 is not registered"):
        writer.write(7, b"\x00\x01\x00\x00", 2_000)
    with pytest.raises(ValueError, match="log time -5"):
        writer.write(cid, b"\x00\x01\x00\x00", -5)
    with pytest.raises(ValueError, match="channel 1"):
        writer.write(cid, b"\x00\x01\x00\x00", 3_000, sequence=1 << 40)
    assert writer.messages == 10
    writer.flush()  # as the recorder's timer does: a killed recorder keeps this chunk
    cut = tmp_path / "copy.mcap"
    cut.write_bytes(path.read_bytes())
    warnings: list[str] = []
    got = [deserialize_message(m.data, String).data
           for m in mcap_io.read_messages(cut, warnings=warnings)]
    assert got == [f"m{k}" for k in range(10)]
    assert "does not end with the MCAP magic" in warnings[0]
    writer.write(cid, serialize_message(String(data="last")), 5_000)
    writer.close()
    info = mcap_io.read_info(path)
    assert info.complete and info.chunks == 2 and info.message_count == 11
    assert (info.start_ns, info.end_ns) == (1_000, 5_000)
    # a chunk as old as flush_period is closed by the write that finds it so
    aged = tmp_path / "aged.mcap"
    writer = mcap_io.McapWriter(aged, flush_period=0.0)
    cid = writer.channel("/s", "std_msgs/msg/String", mcap_io.qos_yaml([LATCHED]))
    for k in range(3):
        writer.write(cid, serialize_message(String(data=f"m{k}")), 1_000 + k)
    writer.close()
    assert mcap_io.read_info(aged).chunks == 3
