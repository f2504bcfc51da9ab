"""The Fast DDS profile of every process :func:`omni_runtime.process.run_nodes` runs.

Fast DDS reads its default participant profile from the file ``FASTRTPS_DEFAULT_PROFILES_FILE``
names when a process's participant is made. :func:`process_profile` writes the file for a
process (to the temp dir, once per content) with what the stack needs of Fast DDS:

* **A shared-memory segment of** :data:`SHM_SEGMENT_BYTES` (16 MiB; Fast DDS's default is
  512 kiB). Fast DDS copies every message a process sends over shared memory into that
  process's own segment. A reader killed (SIGKILL) leaves some of those buffers taken: the
  ones it was processing, and the ones queued on its port until a new process on that port
  takes them (Fast DDS 2.14; eProsima/Fast-DDS issues 5053 and 5469 are of this family). A
  camera image of 240 x 240 rgb8 is 173 kB: a default segment holds three, so one or two such
  losses leave no room for an image, and the writer (the simulator) sends no image to anyone
  again, a restarted vision included, while its small messages still fit.
* **A participant id** (``OMNI_DDS_PARTICIPANT_ID``; without it Fast DDS takes the lowest one
  free), which the launcher's supervisor gives each process it starts, in turn from
  :func:`supervised_ids`. A participant's ports follow from its id. With the lowest free id a
  restarted process took its dead predecessor's, and its shared-memory port; now and then
  Fast DDS 2.14 then deletes that port's segment and makes a new one, while its peers keep
  writing into the one they have open (the bug eProsima/Fast-DDS pull request 4728 fixes):
  nothing reaches the new process on that port again. Taken in turn, an id comes back only
  after the others of the pool (24 for up to 8 processes, one per process and 16 more
  beyond), and the new holder of a dead port frees what was queued on it.
* **Discovery of every participant id** (``maxInitialPeersRange`` 120 on the UDP transport:
  every id of a domain). Localhost discovery sends a participant's announcements to the
  ports of the ids in that range; rmw_fastrtps's own is 32, and a 4v4 one process per node
  (about 55) has more: the processes of ids 32 and up never found each other, and the match
  stood still at 0.4 s of sim time for the 450 s of its timeout.
* **Intra-process delivery's property** (``fastdds.ignore_local_endpoints``,
  :mod:`omni_runtime.intra`), when the process has it on.

Measured (one image writer at 300 Hz, two readers, and a third SIGKILLed and restarted every
4 s; a restart fails when it gets no image in 4 s):

* 512 kiB, lowest free id (Fast DDS's defaults): in one run the writer stalled for every
  reader at the first kill; another got stuck for good at the 26th (13 of 40 failed);
* 8 MiB, lowest free id: the 51st restart failed, and of two readers started next, the one on
  the dead port got no image and the one on a new id got all of them;
* 16 MiB, a new id every time (60 to 119): the writer stalled for good at the 35th restart,
  the segment full of what was queued on 34 dead ports;
* 16 MiB, ids 8 to 31 in turn (this module's pool for up to 8 processes): 63 of 63 restarts
  got images, the other readers kept their rate; at the 64th the writer stalled for good.
  What killed readers hold adds up (about 260 kB a kill here): a process's segment outlasts
  some 60 kills of its image readers at ten times the camera's rate, and a restarted writer
  starts with a new one.

A process killed by a signal leaves its segment in ``/dev/shm``, up to 16 MiB of memory until the
machine restarts (Fast DDS never removes another process's; ``fastdds shm clean`` does by hand).
:func:`remove_dead_segments` does what that command does, for the launcher's supervisor after a
process of its has died: a segment whose lock file (``fastrtps_<id>_el``, which its owner holds
locked with ``flock`` while it lives) can be locked has no owner any more. Ports are left alone.

A profile the environment names is the user's (the team hosts' loopback-only one, say): it is
kept, transports and all, with only the property and the id added. With
``FASTDDS_BUILTIN_TRANSPORTS`` set (the venue's UDPv4-only hosts, :mod:`omni_bringup.venue`)
no transports are set either.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import os
import re
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

__all__ = [
    "DISCOVERED_IDS",
    "FIRST_SUPERVISED_ID",
    "PARTICIPANT_ID_VAR",
    "PROFILE_VARS",
    "SHM_SEGMENT_BYTES",
    "is_own_profile",
    "participant_id_from_env",
    "process_profile",
    "remove_dead_segments",
    "supervised_ids",
    "user_profile",
]

#: The environment variables that name a Fast DDS profile file (the first is the one set here).
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: The shared-memory segment of a process (module docstring: why this size).
SHM_SEGMENT_BYTES = 16 * 1024 * 1024
#: The environment variable with a process's participant id (module docstring).
PARTICIPANT_ID_VAR = "OMNI_DDS_PARTICIPANT_ID"
#: The first id the launcher's supervisor gives (:func:`supervised_ids`): 0 to 7 are left to the
#: processes that take the lowest free one (a test's, omni-match's observer, ros2 tools). An id
#: some other process took is no harm: Fast DDS moves to free ports.
FIRST_SUPERVISED_ID = 8
#: Participant ids localhost discovery reaches: rmw_fastrtps sends its announcements to the
#: ports of ids 0 to 31 only; this module's UDP transport widens that to every id of a domain
#: (``maxInitialPeersRange``; module docstring).
DISCOVERED_IDS = 120
_RMW_DISCOVERED_IDS = 32
#: Ids of a pool beyond the supervisor's processes: a restarted process takes the next free
#: one, and a dead process's id (its port) comes back only after these many others
_SPARE_IDS = 16

_NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
_PREFIX = "omni-dds"

_TRANSPORTS = f"""
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>omni_shm</transport_id>
        <type>SHM</type>
        <segment_size>{SHM_SEGMENT_BYTES}</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>omni_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>{DISCOVERED_IDS}</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>"""

_USER_TRANSPORTS = """
        <userTransports>
          <transport_id>omni_shm</transport_id>
          <transport_id>omni_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>"""

_PROPERTY = """
        <propertiesPolicy>
          <properties>
            <property>
              <name>fastdds.ignore_local_endpoints</name>
              <value>true</value>
            </property>
          </properties>
        </propertiesPolicy>"""


def supervised_ids(processes: int, env: Mapping[str, str]) -> range:
    """The participant ids a supervisor of ``processes`` processes gives them, in turn, with
    ``env`` their environment (module docstring).

    With this module's transports (no profile of the user's, no ``FASTDDS_BUILTIN_TRANSPORTS``),
    discovery reaches every id: the pool holds one id per process and :data:`_SPARE_IDS` more
    (at least 24), so a 4v4 one process per node (about 55) gets an id each. Otherwise the
    transports are not this module's and rmw_fastrtps's localhost discovery reaches ids 0 to
    31 only (measured: participants of ids 33 and 34 never found each other, 31 and 32 did):
    the pool is 8 to 31, and beyond its 24 live processes the others get Fast DDS's pick."""
    own = not env.get("FASTDDS_BUILTIN_TRANSPORTS") and not user_profile(env)
    end = (min(DISCOVERED_IDS, max(_RMW_DISCOVERED_IDS,
                                   FIRST_SUPERVISED_ID + processes + _SPARE_IDS)) if own
           else _RMW_DISCOVERED_IDS)
    return range(FIRST_SUPERVISED_ID, end)


def participant_id_from_env() -> int | None:
    """``OMNI_DDS_PARTICIPANT_ID`` (unset or empty: None); ValueError for anything but an id
    of 0 to 119."""
    text = os.environ.get(PARTICIPANT_ID_VAR, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 119:
        raise ValueError(f"{PARTICIPANT_ID_VAR}={text!r}: a participant id is 0 to 119")
    return value


def _own(transports: bool, intra_process: bool, participant_id: int | None) -> str:
    """The profile of a process whose environment names none."""
    pid = ("" if participant_id is None else
           f"\n        <participantID>{participant_id}</participantID>")
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="{_NS}">
  <profiles>{_TRANSPORTS if transports else ""}
    <participant profile_name="omni_process" is_default_profile="true">
      <rtps>{pid}{_USER_TRANSPORTS if transports else ""}{_PROPERTY if intra_process else ""}
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def process_profile(base: str | None, *, intra_process: bool,
                    participant_id: int | None = None) -> Path | None:
    """The profile file a process is to run with (module docstring), or None: keep ``base``
    as it is (or Fast DDS's defaults, when ``base`` is None and there is nothing to set).

    ``base`` is the profile the environment names (None or "": none). One that cannot be read
    or parsed raises ``ValueError`` when something is to be added to it."""
    if base:
        if not intra_process and participant_id is None:
            return None
        return _written(_merged(base, intra_process, participant_id), merged=True)
    transports = not os.environ.get("FASTDDS_BUILTIN_TRANSPORTS")
    if not (transports or intra_process or participant_id is not None):
        return None
    return _written(_own(transports, intra_process, participant_id), merged=False)


def is_own_profile(path: str) -> bool:
    """Whether ``path`` is one of :func:`process_profile`'s files not merged into a user's:
    transports, the property and a participant id at most, nothing of discovery."""
    name = Path(path).name
    return (Path(path).parent == Path(tempfile.gettempdir())
            and name.startswith(f"{_PREFIX}-{os.getuid()}-") and "-merged-" not in name)


def user_profile(env: Mapping[str, str]) -> str:
    """The profile of the user's that ``env`` names (the first of :data:`PROFILE_VARS` set
    to a file that is not one of :func:`process_profile`'s own), or ""."""
    return next((env[v] for v in PROFILE_VARS if env.get(v) and not is_own_profile(env[v])), "")


def _written(text: str, *, merged: bool) -> Path:
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    kind = "merged-" if merged else ""
    path = Path(tempfile.gettempdir()) / f"{_PREFIX}-{os.getuid()}-{kind}{digest}.xml"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path


def _merged(base: str, intra_process: bool, participant_id: int | None) -> str:
    """The user's profile ``base`` with the property and the participant id added to its
    default participant (or a default participant of them alone added, when it has none)."""
    ET.register_namespace("", _NS)
    try:
        root = ET.fromstring(Path(base).read_text())
    except (OSError, ET.ParseError) as err:
        raise ValueError(f"Fast DDS profile {base}: {err}") from None
    q = functools.partial("{{{}}}{}".format, _NS)
    profiles = root if root.tag == q("profiles") else root.find(q("profiles"))
    if profiles is None:
        raise ValueError(f"Fast DDS profile {base}: no <profiles> element")
    ours = ET.fromstring(_own(False, intra_process, participant_id)).find(
        f"{q('profiles')}/{q('participant')}")
    assert ours is not None
    defaults = [p for p in profiles.iter(q("participant"))
                if p.get("is_default_profile") == "true"]
    if not defaults:
        profiles.append(ours)
        return ET.tostring(root, encoding="unicode")
    ours_rtps = ours.find(q("rtps"))
    assert ours_rtps is not None
    for participant in defaults:
        rtps = participant.find(q("rtps"))
        if rtps is None:
            rtps = ET.SubElement(participant, q("rtps"))
        for element in ours_rtps:
            if element.tag == q("participantID"):
                for old in rtps.findall(q("participantID")):
                    rtps.remove(old)
                rtps.insert(0, element)
                continue
            parent = rtps  # the property, under propertiesPolicy/properties
            for tag in ("propertiesPolicy", "properties"):
                child = parent.find(q(tag))
                parent = child if child is not None else ET.SubElement(parent, q(tag))
            parent.extend(element.iter(q("property")))
    return ET.tostring(root, encoding="unicode")


_SEGMENT = re.compile(r"fastrtps_[0-9a-f]{16}_el")


def remove_dead_segments(folder: str = "/dev/shm", min_age: float = 10.0) -> int:
    """Remove the Fast DDS shared-memory segments of this user whose owner is gone (module
    docstring); return how many. One younger than ``min_age`` s is left: its owner may be
    between making its lock file and locking it."""
    removed = 0
    now = time.time()
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    for name in names:
        if not _SEGMENT.fullmatch(name):
            continue
        lock = os.path.join(folder, name)
        try:
            fd = os.open(lock, os.O_RDONLY)
        except OSError:
            continue
        try:
            info = os.fstat(fd)
            if info.st_uid != os.getuid() or now - info.st_mtime < min_age:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # its owner lives
            for path in (lock.removesuffix("_el"), lock):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(path)
            removed += 1
        finally:
            os.close(fd)
    return removed
