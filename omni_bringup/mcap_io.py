"""MCAP files of omni-soccer in the ros2 profile: the writer of the recorder, the reader of
``omni-replay`` (DESIGN.md "Recording"). Pure Python: no rclpy here.

What a recording holds:

* the Header record with profile ``ros2``;
* per type a Schema with encoding ``ros2msg`` and the FULL definition: the ``.msg`` text of the
  type, then every nested type in rosbag2's form (a line of 80 ``=``, ``MSG: pkg/Type``, its
  text), read from the installed ``share/<pkg>/msg/*.msg`` files, so that every nested type is
  resolvable from the file alone (Foxglove, ``rosbags`` and ``mcap_ros2`` need nothing else);
* per topic a Channel with encoding ``cdr`` and the metadata ``offered_qos_profiles``: the YAML
  list rosbag2 (Jazzy) writes, one entry per publisher seen when the topic was subscribed;
* a Metadata record ``omni_soccer``: git revision, seed, parameters, whatever the caller adds;
  and, written by the recorder as it closes the file, ``omni_soccer_cost``: the CPU time of the
  recorder's process and of the taps that fed it, and its wall time (``omni-replay info``'s
  "Recording cost");
* Chunks (zstd, lz4 or uncompressed) with their message indexes, flushed to the operating system
  as each one completes, so that after a SIGKILL every complete chunk stays readable; a finished
  file ends with the summary (statistics, chunk and metadata indexes) and the footer.

Message times: ``log_time`` is when the recorder received the message; ``publish_time`` is the
message's ``header.stamp`` when the type starts with a ``std_msgs/Header`` (or, as
``rosgraph_msgs/Clock``, with a ``builtin_interfaces/Time``), else the log time.

Reading: :func:`read_info` answers from the summary section (fast on any size); a file without
one (killed or cut) is scanned chunk by chunk up to the first damaged record, and the answer says
so in ``warnings``. :func:`read_messages` does the same for the messages. A file that cannot be
read at all raises :class:`RecordingError` with what is wrong, never a bare library exception.
"""

from __future__ import annotations

import dataclasses
import functools
import heapq
import io
import os
import re
import struct
import sys
import time
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader, breakup_chunk, get_chunk_data_stream

__all__ = [
    "COMPRESSIONS", "COST_METADATA_NAME", "METADATA_NAME", "PAUSES_METADATA_NAME", "PROFILE",
    "Info", "McapWriter",
    "RecordedMessage", "RecordingError", "TopicInfo", "default_compression", "header_stamp_ns",
    "message_definition", "parse_qos_yaml", "qos_yaml", "read_info", "read_messages",
]

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
METADATA_NAME = "omni_soccer"
COST_METADATA_NAME = "omni_soccer_cost"
"""What the recording cost, written by the recorder as it closes the file
(:meth:`omni_bringup.recorder.RecorderNode.cost`)."""
PAUSES_METADATA_NAME = "omni_soccer_pauses"
"""When a recording was paused (:meth:`omni_bringup.recorder.RecorderNode.pause_record`),
written as it closes a file that was."""
MAGIC = b"\x89MCAP0\r\n"
COMPRESSIONS = ("zstd", "lz4", "none")
_SEPARATOR = "=" * 80
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
#: RMW_DURATION_INFINITE as rosbag2 writes it
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


class RecordingError(Exception):
    """A recording that cannot be read or written; the message says what and where."""


# -- message definitions ---------------------------------------------------------------------
def interface_dirs() -> list[Path]:
    """The ``share`` folders where installed interface packages keep their ``msg/*.msg``: the
    ament prefixes, then this interpreter's prefix (the venv)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in out:
            out.append(share)
    return out


def _split_type(type_name: str, package: str = "") -> tuple[str, str]:
    """``pkg/msg/Type``, ``pkg/Type`` or (inside ``package``) ``Type`` -> (pkg, Type)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    if len(parts) == 1 and package:
        return package, parts[0]
    raise RecordingError(f"message type {type_name!r} is not of the form pkg/msg/Type")


def _msg_text(package: str, name: str, dirs: Sequence[Path]) -> str:
    for share in dirs:
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    where = ", ".join(str(d) for d in dirs) or "(no share folder)"
    raise RecordingError(f"no definition of {package}/msg/{name}: {package}/msg/{name}.msg is "
                         f"not under {where}")


def _field_types(text: str, package: str) -> list[tuple[str, str]]:
    """The (pkg, Type) of every non-primitive field of a ``.msg`` text, in order."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # a constant (TYPE NAME=VALUE) names no nested type
        base = re.sub(r"\[.*\]$", "", tokens[0]).split("<=", 1)[0]
        if base in _PRIMITIVES:
            continue
        out.append(_split_type(base, package))
    return out


def message_definition(type_name: str, dirs: Sequence[Path] | None = None) -> str:
    """The full ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``): its ``.msg`` text,
    then each nested type once, depth first, as rosbag2 writes it."""
    dirs = interface_dirs() if dirs is None else dirs
    package, name = _split_type(type_name)
    main = _msg_text(package, name, dirs)
    parts = [main.rstrip("\n")]
    seen = {(package, name)}
    stack = list(reversed(_field_types(main, package)))
    while stack:
        pkg, nested = stack.pop()
        if (pkg, nested) in seen:
            continue
        seen.add((pkg, nested))
        text = _msg_text(pkg, nested, dirs)
        parts.append(f"{_SEPARATOR}\nMSG: {pkg}/{nested}\n{text.rstrip(chr(10))}")
        stack.extend(reversed(_field_types(text, pkg)))
    return "\n".join(parts) + "\n"


def stamped_type(definition: str) -> bool:
    """True when a definition's first field is a ``std_msgs/Header`` or a
    ``builtin_interfaces/Time``: the CDR then starts with that stamp."""
    main = definition.split(_SEPARATOR, 1)[0]
    for line in main.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            first = line.split()[0]
            return first in ("std_msgs/Header", "builtin_interfaces/Time", "Header",
                             "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    return False


#: a CDR stamp (sec int32, nanosec uint32) big endian (encapsulation 0x0000), little (0x0001)
_STAMP = (struct.Struct(">iI"), struct.Struct("<iI"))


def header_stamp_ns(data: bytes | memoryview) -> int | None:
    """The leading ``builtin_interfaces/Time`` of a CDR message (sec int32, nanosec uint32
    after the 4-byte encapsulation header), in nanoseconds; None if it is not readable."""
    if len(data) < 12 or data[0] != 0:
        return None
    sec, nanosec = _STAMP[data[1] & 1].unpack_from(data, 4)
    if nanosec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nanosec


# -- QoS --------------------------------------------------------------------------------------
#: libyaml's loader where PyYAML has it: 134 channels of a match parse in ms, not seconds
_YAML_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: and its dumper (the same text, a fifth of the CPU: the recorder writes one per topic)
_YAML_DUMPER: Any = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

def _duration(ns: int | Mapping[str, Any] | None) -> dict[str, int]:
    if isinstance(ns, Mapping):  # as parse_qos_yaml read it back
        try:
            ns = int(ns.get("sec", 0)) * 1_000_000_000 + int(ns.get("nsec", 0))
        except (TypeError, ValueError):
            ns = None
    if ns is None or ns <= 0 or ns >= 9223372036854775807:
        return dict(_INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_yaml(profiles: Iterable[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` YAML of rosbag2 (Jazzy, version 9: policies as words) for
    profiles given as mappings with ``history``, ``depth``, ``reliability``, ``durability``
    (words as rmw names them: keep_last, reliable, transient_local ...) and optionally
    ``deadline``, ``lifespan``, ``liveliness_lease_duration`` in nanoseconds (0 or None:
    infinite) or as ``{sec, nsec}`` (what :func:`parse_qos_yaml` returns), ``liveliness``,
    ``avoid_ros_namespace_conventions``."""
    out = []
    for p in profiles:
        out.append({
            "history": str(p.get("history", "keep_last")),
            "depth": int(p.get("depth", 0)),
            "reliability": str(p.get("reliability", "reliable")),
            "durability": str(p.get("durability", "volatile")),
            "deadline": _duration(p.get("deadline")),
            "lifespan": _duration(p.get("lifespan")),
            "liveliness": str(p.get("liveliness", "automatic")),
            "liveliness_lease_duration": _duration(p.get("liveliness_lease_duration")),
            "avoid_ros_namespace_conventions": bool(p.get("avoid_ros_namespace_conventions",
                                                          False)),
        })
    return yaml.dump(out, Dumper=_YAML_DUMPER, sort_keys=False)  # a safe dumper


@functools.lru_cache(maxsize=256)
def _qos_items(text: str) -> tuple[dict[str, Any], ...]:
    try:
        items = yaml.load(text, Loader=_YAML_LOADER) if text else []  # a safe loader
    except yaml.YAMLError:
        return ()
    if not isinstance(items, list):
        return ()
    return tuple(dict(i) for i in items if isinstance(i, dict))


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """``offered_qos_profiles`` back into mappings (empty or unreadable: no profiles). The
    channels of a recording mostly share a few texts: each is parsed once."""
    return [dict(i) for i in _qos_items(text)]


def latched(profiles: Sequence[Mapping[str, Any]]) -> bool:
    """A topic is latched when every recorded publisher offered transient_local durability."""
    return bool(profiles) and all(p.get("durability") == "transient_local" for p in profiles)


# -- writing ----------------------------------------------------------------------------------
def default_compression() -> str:
    """zstd when the zstandard library is there, else lz4, else none."""
    try:
        import zstandard  # noqa: F401
        return "zstd"
    except ImportError:
        pass
    try:
        import lz4.frame  # noqa: F401
        return "lz4"
    except ImportError:
        return "none"


def _compressor(compression: str) -> tuple[str, Any]:
    """The chunk's ``compression`` field and a function from records to their compressed bytes
    (zstd at level 1: 0.66 against 0.96 us a message at level 3, the mcap library's,
    for a 4 % larger file; lz4 frames; none)."""
    if compression == "zstd":
        import zstandard

        return "zstd", zstandard.ZstdCompressor(level=1).compress
    if compression == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress
    return "", bytes


def _record(record: Any) -> bytes:
    """One of the mcap library's record objects (header, schema, channel, metadata, summary
    records) as bytes: the records written once, not per message."""
    builder = RecordBuilder()
    record.write(builder)
    return bytes(builder.end())


#: opcode, record length, channel id, sequence, log time, publish time: a Message record's head
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
#: opcode, record length, start and end time, uncompressed size and CRC: a Chunk record's head
_CHUNK_HEAD = struct.Struct("<BQQQQI")
_MESSAGE_BODY = _MESSAGE_HEAD.size - 9  # the head's bytes after opcode and length
#: a Chunk record's bytes before its compressed records but the opcode and length: the head's
#: rest, the compression name's length and the records' length (the name is added to it)
_CHUNK_BODY = _CHUNK_HEAD.size - 9 + 4 + 8


class McapWriter:
    """A ros2-profile MCAP file being written (see the module docstring).

    The records of a message (the MCAP specification's Message, op 0x05) are packed by this
    class into the open chunk (a ``bytearray``) with one precomputed ``struct``, and its log time
    and offset appended to its channel's message index list: a few microseconds per message
    (the mcap library's ``Writer.add_message`` builds a record object and a dozen writes per
    message). When the open chunk reaches ``chunk_size`` bytes or is ``flush_period`` seconds old
    (wall), it is compressed and written as a Chunk (op 0x06, with the CRC32 of its uncompressed
    records) followed by one Message Index (op 0x07) per channel in it, and pushed to the
    operating system, so a killed recorder loses at most the open chunk. Schemas, channels and
    the metadata are written in the data section as they are registered (before any chunk that
    holds their messages); :meth:`close` writes the Data End, the summary (schemas, channels,
    statistics, chunk and metadata indexes, summary offsets) and the footer. The records written
    once are built by the mcap library's record classes.
    """

    def __init__(self, path: str | Path, *, compression: str = "zstd",
                 chunk_size: int = 4 * 1024 * 1024, flush_period: float = 1.0,
                 library: str = "omni-soccer", dirs: Sequence[Path] | None = None) -> None:
        if compression not in COMPRESSIONS:
            raise RecordingError(f"compression {compression!r}: allowed: "
                                 f"{', '.join(COMPRESSIONS)}")
        try:
            self._compression, self._compress = _compressor(compression)
        except ImportError as err:
            raise RecordingError(f"compression {compression!r} is not available: "
                                 f"{err}") from None
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (closed by close())
        except OSError as err:
            raise RecordingError(f"cannot write {self.path}: {err.strerror}") from None
        self._pos = 0  # bytes written to the file so far
        self.chunk_size = chunk_size
        self.flush_period = flush_period
        self._dirs = dirs
        self._schemas: dict[str, tuple[int, bool]] = {}
        self._schema_records: list[Schema] = []
        self._channels: list[Channel] = []
        self._stamped: set[int] = set()  # channels whose messages start with a stamp
        self._chunk = bytearray()  # the records of the open chunk
        self._index: dict[int, list[int]] = {}  # channel -> log time, offset, log time, ...
        self._due = 0.0  # time.monotonic() by which the open chunk is closed
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}  # channel -> messages in the closed chunks
        self._start_ns: int | None = None
        self._end_ns = 0
        self.messages = 0
        self.bytes = 0
        self.closed = False
        self._emit(MAGIC + _record(Header(profile=PROFILE, library=library)))
        self._file.flush()

    def _emit(self, data: bytes | bytearray) -> None:
        self._file.write(data)
        self._pos += len(data)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        record = _record(Metadata(name=name, metadata={str(k): str(v) for k, v in data.items()}))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(record),
                                                    name=name))
        self._emit(record)
        self._file.flush()

    def schema(self, type_name: str, definition: str | None = None) -> int:
        """The schema id of ``type_name`` (``pkg/msg/Type``), registered once with its full
        definition."""
        if type_name not in self._schemas:
            text = message_definition(type_name, self._dirs) if definition is None else definition
            sid = len(self._schema_records) + 1
            if sid > 0xFFFF:
                raise RecordingError(f"{self.path}: more than 65535 schemas")
            record = Schema(id=sid, name=type_name, encoding=SCHEMA_ENCODING, data=text.encode())
            self._emit(_record(record))
            self._schema_records.append(record)
            self._schemas[type_name] = (sid, stamped_type(text))
        return self._schemas[type_name][0]

    def channel(self, topic: str, type_name: str, qos_profiles: str,
                definition: str | None = None) -> int:
        """Register ``topic`` of ``type_name`` with its ``offered_qos_profiles`` YAML."""
        sid = self.schema(type_name, definition)
        cid = len(self._channels) + 1
        if cid > 0xFFFF:
            raise RecordingError(f"{self.path}: more than 65535 channels")
        record = Channel(id=cid, topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=sid,
                         metadata={"offered_qos_profiles": qos_profiles})
        self._emit(_record(record))
        self._channels.append(record)
        if self._schemas[type_name][1]:
            self._stamped.add(cid)
        return cid

    def write(self, channel_id: int, data: bytes | memoryview, log_time: int,
              publish_time: int | None = None, sequence: int = 0) -> None:
        """One CDR message; ``publish_time`` defaults to the header stamp (see module). A time
        or sequence out of the record's range raises ValueError, an unknown channel
        RecordingError; the file is unchanged then."""
        if publish_time is None:
            publish_time = log_time
            if channel_id in self._stamped:
                stamp = header_stamp_ns(data)
                if stamp is not None and stamp >= 0:
                    publish_time = stamp
        chunk = self._chunk
        offset = len(chunk)
        try:
            head = _MESSAGE_HEAD.pack(5, _MESSAGE_BODY + len(data), channel_id, sequence,
                                      log_time, publish_time)
        except struct.error as err:
            raise ValueError(f"a message on channel {channel_id} at log time {log_time!r}: "
                             f"{err}") from None
        index = self._index.get(channel_id)
        if index is None:
            if not 0 < channel_id <= len(self._channels):
                raise RecordingError(f"channel {channel_id} is not registered")
            index = self._index[channel_id] = []
        if not offset:
            self._due = time.monotonic() + self.flush_period
        chunk += head
        chunk += data
        index.append(log_time)
        index.append(offset)
        self.messages += 1
        self.bytes += len(data)
        if offset >= self.chunk_size or time.monotonic() >= self._due:
            self.flush()

    def maybe_flush(self) -> None:
        """Close the open chunk if it is older than ``flush_period`` (call it from a timer)."""
        if self._chunk and time.monotonic() >= self._due:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it has messages) and push everything to the OS."""
        if self._chunk:
            self._write_chunk()
        self._file.flush()

    def _write_chunk(self) -> None:
        records, index = self._chunk, self._index
        self._chunk, self._index = bytearray(), {}
        times = [entries[0::2] for entries in index.values()]
        start, end = min(min(t) for t in times), max(max(t) for t in times)
        data = self._compress(records)
        name = self._compression.encode()
        head = _CHUNK_HEAD.pack(6, _CHUNK_BODY + len(name) + len(data), start, end, len(records),
                                zlib.crc32(records))
        chunk_start = self._pos
        self._emit(head + struct.pack("<I", len(name)) + name + struct.pack("<Q", len(data)))
        self._emit(data)
        chunk_length = self._pos - chunk_start
        offsets: dict[int, int] = {}
        parts = []
        pos = self._pos
        for cid in sorted(index):
            entries = index[cid]
            n = len(entries)
            part = struct.pack(f"<BQHI{n}Q", 7, 6 + 8 * n, cid, 8 * n, *entries)
            offsets[cid] = pos
            pos += len(part)
            parts.append(part)
            self._counts[cid] = self._counts.get(cid, 0) + n // 2
        self._emit(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=offsets,
            message_index_length=pos - chunk_start - chunk_length,
            compression=self._compression, compressed_size=len(data),
            uncompressed_size=len(records)))
        self._start_ns = start if self._start_ns is None else min(self._start_ns, start)
        self._end_ns = max(self._end_ns, end)

    def close(self) -> None:
        """Write the last chunk, the summary and the footer; close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            if self._chunk:
                self._write_chunk()
            self._emit(_record(DataEnd(data_section_crc=0)))
            self._emit(self._summary())
            self._file.flush()
        finally:
            self._file.close()

    def _summary(self) -> bytes:
        """The summary section, its offsets, the footer and the closing magic."""
        start = self._pos
        stats = Statistics(
            message_count=sum(self._counts.values()), schema_count=len(self._schema_records),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_ns or 0, message_end_time=self._end_ns,
            channel_message_counts=dict(sorted(self._counts.items())))
        groups: list[tuple[int, list[Any]]] = [
            (Opcode.SCHEMA, self._schema_records), (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [stats]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes)]
        summary = bytearray()
        offsets = []
        for opcode, records in groups:
            if records:
                group = b"".join(_record(r) for r in records)
                offsets.append(SummaryOffset(group_opcode=opcode,
                                             group_start=start + len(summary),
                                             group_length=len(group)))
                summary += group
        offset_start = start + len(summary)
        summary += b"".join(_record(o) for o in offsets)
        # the footer's CRC covers the summary and the footer up to the CRC itself
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, start, offset_start),
                         zlib.crc32(summary))
        summary += _record(Footer(summary_start=start, summary_offset_start=offset_start,
                                  summary_crc=crc))
        return bytes(summary + MAGIC)


# -- reading ----------------------------------------------------------------------------------
@dataclass
class TopicInfo:
    topic: str
    type: str
    count: int
    qos: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class Info:
    """What ``omni-replay info`` prints about a recording."""

    path: Path
    size: int
    profile: str = ""
    library: str = ""
    message_count: int = 0
    start_ns: int = 0
    end_ns: int = 0
    chunks: int = 0
    compression: dict[str, int] = field(default_factory=dict)  # chunks per compression
    topics: list[TopicInfo] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = True  # False: read by a scan, the summary missing or damaged
    warnings: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) * 1e-9


@dataclass
class RecordedMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    channel_id: int
    qos: list[dict[str, Any]]


def _open(path: str | Path) -> tuple[Path, IO[bytes], int]:
    p = Path(path)
    try:
        f = open(p, "rb")  # noqa: SIM115 (the caller closes it)
    except OSError as err:
        raise RecordingError(f"cannot open {p}: {err.strerror}") from None
    size = os.fstat(f.fileno()).st_size
    head = f.read(len(MAGIC))
    if head != MAGIC[:len(head)] or len(head) < len(MAGIC):
        f.close()
        if len(head) < len(MAGIC) and head == MAGIC[:len(head)]:
            raise RecordingError(f"{p}: truncated inside the MCAP header ({size} bytes): no "
                                 "message can be read")
        raise RecordingError(f"{p}: not an MCAP file (its first bytes are not the MCAP magic)")
    f.seek(0)
    return p, f, size


def _summary_reader(f: IO[bytes], size: int) -> tuple[SeekingReader, Any]:
    """A seeking reader and the summary of a finished file; raises :class:`_NoSummaryError`."""
    f.seek(max(0, size - len(MAGIC)))
    if size < 2 * len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
        raise _NoSummaryError("the file does not end with the MCAP magic: it was not finished "
                         "(the recorder was killed) or it was cut")
    f.seek(0)
    try:
        reader = SeekingReader(f, validate_crcs=True)
        summary = reader.get_summary()
    except Exception as err:  # the mcap reader raises many kinds on damaged bytes
        raise _NoSummaryError(f"its summary is damaged ({_reason(err)})") from None
    if summary is None or summary.statistics is None:
        raise _NoSummaryError("it has no summary section")
    return reader, summary


class _NoSummaryError(Exception):
    """A file whose summary cannot be used: read it by a scan."""


def _summary_info(p: Path, f: IO[bytes], size: int) -> Info:
    reader, summary = _summary_reader(f, size)
    header = reader.get_header()
    stats = summary.statistics
    info = Info(path=p, size=size, profile=header.profile, library=header.library,
                message_count=stats.message_count, start_ns=stats.message_start_time,
                end_ns=stats.message_end_time, chunks=len(summary.chunk_indexes))
    for ci in summary.chunk_indexes:
        name = ci.compression or "none"
        info.compression[name] = info.compression.get(name, 0) + 1
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        info.topics.append(TopicInfo(ch.topic, schema.name if schema else "",
                                     stats.channel_message_counts.get(cid, 0),
                                     parse_qos_yaml(ch.metadata.get("offered_qos_profiles", ""))))
    for record in reader.iter_metadata():
        info.metadata[record.name] = dict(record.metadata)
    return info


@dataclass(frozen=True)
class _IndexOffsets:
    """A message index record after a chunk: its channel and where in the chunk its messages
    start (offsets into the uncompressed records)."""

    channel_id: int
    offsets: np.ndarray


class _IndexReader(StreamReader):
    """A stream reader that reads the message indexes after each chunk as one array each (the
    mcap library builds a Python object per entry: millions for a killed 10-minute game)."""

    def _read_record(self, opcode: int, length: int) -> Any:
        if opcode == Opcode.MESSAGE_INDEX:
            body = bytes(self._stream.read(length))
            if len(body) < 6:
                raise EndOfFile()
            channel_id, nbytes = struct.unpack_from("<HI", body)
            if nbytes % 16 or 6 + nbytes > len(body):
                raise EndOfFile()
            entries = np.frombuffer(body, dtype="<u8", count=nbytes // 8, offset=6)
            return _IndexOffsets(channel_id, entries[1::2])
        return super()._read_record(opcode, length)


class _Scan:
    """A front-to-back pass over a file without (usable) summary: records up to the first
    damaged one, whose offset and reason go into ``warnings``."""

    def __init__(self, p: Path, f: IO[bytes], size: int, reason: str) -> None:
        self.path, self.file, self.size = p, f, size
        self.warnings = [f"{p.name}: {reason}; read by a scan from the start"]
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.header: Any = None
        self.chunks = 0
        self.compression: dict[str, int] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.ended = False  # DataEnd or Footer seen: every chunk was read

    def records(self) -> Iterator[Any]:
        """Top-level records, chunks kept whole (their content via :meth:`chunk_records`)."""
        self.file.seek(0)
        reader = _IndexReader(self.file, skip_magic=False, emit_chunks=True,
                                validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    self.chunks += 1
                    name = record.compression or "none"
                    self.compression[name] = self.compression.get(name, 0) + 1
                elif isinstance(record, (DataEnd, Footer)):
                    self.ended = True
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Schema):
                    self.schemas[record.id] = record
                elif isinstance(record, Channel):
                    self.channels[record.id] = record
                elif self.header is None and type(record).__name__ == "Header":
                    self.header = record
                yield record
        except Exception as err:  # the mcap reader raises many kinds on a damaged tail
            where = (f"the file ends inside a record (byte {self.file.tell()} of {self.size})"
                     if isinstance(err, (EndOfFile, struct.error)) else _reason(err))
            if self.ended:
                self.warnings.append(f"{self.path.name}: the summary after the data is damaged "
                                     f"({where}); every message was read")
            else:
                self.warnings.append(
                    f"{self.path.name}: {where}; the messages after the last complete chunk "
                    "are lost")

    def chunk_records(self, chunk: Chunk) -> list[Any]:
        try:
            records = breakup_chunk(chunk, validate_crc=True)
        except Exception as err:
            self.warnings.append(f"{self.path.name}: a damaged chunk was skipped "
                                 f"({_reason(err)})")
            return []
        for r in records:
            if isinstance(r, Schema):
                self.schemas[r.id] = r
            elif isinstance(r, Channel):
                self.channels[r.id] = r
        return records


    def chunk_counts(self, chunk: Chunk,
                     index: Sequence[_IndexOffsets] = ()) -> dict[int, tuple[int, int, int]]:
        """channel id -> (messages, first, last log time) of a chunk, its schemas and channels
        registered. With the chunk's message ``index`` the messages are counted from it and only
        the records between them are read (the schemas and channels), the times are the chunk's;
        without, every record's channel and log time is read. Message records are never built
        (a killed 10-minute game has millions)."""
        out: dict[int, tuple[int, int, int]] = {}
        try:
            stream, size = get_chunk_data_stream(chunk, validate_crc=True)
            data = stream.read(size)
            if not index:
                self._walk(data, 0, size, out)
                return out
            starts = np.sort(np.concatenate([i.offsets for i in index])).astype(np.int64)
            if starts.size and int(starts[-1]) + 9 > size:
                raise ValueError("a message index points past the end of its chunk")
            lengths = np.frombuffer(data, dtype=np.uint8)[starts[:, None] + np.arange(1, 9)]
            ends = starts + 9 + lengths.copy().view("<u8").ravel().astype(np.int64)
            # the other records lie between one message's end and the next one's start
            lo = np.concatenate([[0], ends]).astype(np.int64)
            hi = np.concatenate([starts, [size]]).astype(np.int64)
            if np.any(hi < lo):
                raise ValueError("the message index does not match the chunk's records")
            for a, b in zip(lo[hi > lo].tolist(), hi[hi > lo].tolist(), strict=True):
                self._walk(data, a, b, {})
        except Exception as err:
            self.warnings.append(f"{self.path.name}: a damaged chunk was skipped "
                                 f"({_reason(err)})")
            return {}
        t0, t1 = chunk.message_start_time, chunk.message_end_time
        for i in index:
            n = out.get(i.channel_id, (0, t0, t1))[0]
            out[i.channel_id] = (n + len(i.offsets), t0, t1)
        return out

    def _walk(self, data: bytes, pos: int, size: int,
              out: dict[int, tuple[int, int, int]]) -> None:
        """The records of ``data[pos:size]``: messages counted into ``out``, schemas and
        channels registered."""
        while pos + 9 <= size:
            opcode = data[pos]
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            body, pos = pos + 9, pos + 9 + length
            if pos > size:
                raise ValueError("a record runs past the end of the chunk")
            if opcode == Opcode.MESSAGE:
                cid, log_time = struct.unpack_from("<H4xQ", data, body)
                n, lo, hi = out.get(cid, (0, log_time, log_time))
                out[cid] = (n + 1, min(lo, log_time), max(hi, log_time))
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                record = ReadDataStream(io.BytesIO(data[body:pos]))
                if opcode == Opcode.SCHEMA:
                    schema = Schema.read(record)
                    self.schemas[schema.id] = schema
                else:
                    channel = Channel.read(record)
                    self.channels[channel.id] = channel


def _reason(err: BaseException) -> str:
    text = str(err) or type(err).__name__
    return text if len(text) < 200 else text[:200] + "..."


def read_info(path: str | Path) -> Info:
    """Topics, types, counts, times, compression and metadata of a recording; from the summary,
    or by a scan with a warning when the summary is missing (see the module docstring)."""
    p, f, size = _open(path)
    with f:
        try:
            return _summary_info(p, f, size)
        except _NoSummaryError as err:
            scan = _Scan(p, f, size, str(err))
        counts: dict[int, int] = {}
        start = end = None
        chunk: Chunk | None = None  # the last chunk, with the message indexes after it
        index: list[_IndexOffsets] = []

        def count(index: list[_IndexOffsets]) -> None:
            nonlocal start, end
            if chunk is None:
                return
            for cid, (n, lo, hi) in scan.chunk_counts(chunk, index).items():
                counts[cid] = counts.get(cid, 0) + n
                start = lo if start is None else min(start, lo)
                end = hi if end is None else max(end, hi)

        for record in scan.records():
            if isinstance(record, _IndexOffsets):
                index.append(record)
                continue
            count(index)
            chunk, index = None, []
            if isinstance(record, Chunk):
                # its data is a view of the reader's buffer, which the records after it reuse
                chunk = dataclasses.replace(record, data=bytes(record.data))
        count([])  # the file ends after this one: its index may be cut, every record is read
        if scan.header is None:
            raise RecordingError(f"{p}: truncated inside the MCAP header ({size} bytes): no "
                                 "message can be read")
        info = Info(path=p, size=size, profile=scan.header.profile, library=scan.header.library,
                    message_count=sum(counts.values()), start_ns=start or 0, end_ns=end or 0,
                    chunks=scan.chunks, compression=scan.compression, metadata=scan.metadata,
                    complete=False, warnings=scan.warnings)
        for cid, ch in sorted(scan.channels.items()):
            schema = scan.schemas.get(ch.schema_id)
            info.topics.append(TopicInfo(ch.topic, schema.name if schema else "",
                                         counts.get(cid, 0),
                                         parse_qos_yaml(ch.metadata.get("offered_qos_profiles",
                                                                        ""))))
        return info


def read_messages(path: str | Path, topics: Sequence[str] | None = None,
                  start_ns: int | None = None, end_ns: int | None = None,
                  warnings: list[str] | None = None) -> Iterator[RecordedMessage]:
    """The messages of ``topics`` (None: all) with ``start_ns <= log_time < end_ns``, in log
    time order. Problems (a scan instead of the summary, a damaged tail) are appended to
    ``warnings``; a file that cannot be read at all raises :class:`RecordingError`.

    On a scan the order is log time within a window: a message is released once a chunk starting
    after it has been read (the recorder's chunks overlap in log time only by the few messages it
    had in its queues)."""
    p, f, size = _open(path)
    want = None if topics is None else set(topics)
    with f:
        try:
            reader, summary = _summary_reader(f, size)
        except _NoSummaryError as err:
            yield from _scan_messages(p, f, size, str(err), want, start_ns, end_ns, warnings)
            return
        qos = {cid: parse_qos_yaml(ch.metadata.get("offered_qos_profiles", ""))
               for cid, ch in summary.channels.items()}
        try:
            for schema, channel, message in reader.iter_messages(
                    topics=None if want is None else list(want), start_time=start_ns,
                    end_time=end_ns, log_time_order=True):
                yield RecordedMessage(channel.topic, schema.name if schema else "",
                                      message.log_time, message.publish_time, message.data,
                                      channel.id, qos.get(channel.id, []))
        except (McapError, zlib.error, struct.error, EOFError, ValueError, KeyError) as err:
            raise RecordingError(f"{p}: damaged data: {_reason(err)}") from None


def _scan_messages(p: Path, f: IO[bytes], size: int, reason: str, want: set[str] | None,
                   start_ns: int | None, end_ns: int | None,
                   warnings: list[str] | None) -> Iterator[RecordedMessage]:
    scan = _Scan(p, f, size, reason)
    heap: list[tuple[int, int, RecordedMessage]] = []
    qos: dict[int, list[dict[str, Any]]] = {}  # per channel: one list its messages share
    n = 0
    for record in scan.records():
        if not isinstance(record, Chunk):
            continue
        for r in scan.chunk_records(record):
            if not isinstance(r, Message):
                continue
            ch = scan.channels.get(r.channel_id)
            if ch is None or (want is not None and ch.topic not in want):
                continue
            if (start_ns is not None and r.log_time < start_ns) or (
                    end_ns is not None and r.log_time >= end_ns):
                continue
            if ch.id not in qos:
                qos[ch.id] = parse_qos_yaml(ch.metadata.get("offered_qos_profiles", ""))
            schema = scan.schemas.get(ch.schema_id)
            msg = RecordedMessage(ch.topic, schema.name if schema else "", r.log_time,
                                  r.publish_time, r.data, ch.id, qos[ch.id])
            heapq.heappush(heap, (r.log_time, n, msg))
            n += 1
        while heap and heap[0][0] < record.message_start_time:
            yield heapq.heappop(heap)[2]
    if scan.header is None:
        raise RecordingError(f"{p}: truncated inside the MCAP header ({size} bytes): no "
                             "message can be read")
    while heap:
        yield heapq.heappop(heap)[2]
    if warnings is not None:
        warnings.extend(scan.warnings)

