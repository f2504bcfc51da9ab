"""omni_runtime.dds_profile: the Fast DDS profile a process of the stack runs with (whether Fast
DDS takes it is checked in a real process by tests/node/test_intra_process.py), and the sweep of
dead processes' shared-memory segments (on real ones: tests/node/test_launcher.py)."""

from __future__ import annotations

import fcntl
import os
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from omni_runtime.dds_profile import (
    DISCOVERED_IDS,
    PARTICIPANT_ID_VAR,
    SHM_SEGMENT_BYTES,
    is_own_profile,
    participant_id_from_env,
    process_profile,
    remove_dead_segments,
    supervised_ids,
)
from team_link.core import localhost_profile

NS = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _participant(path: Path) -> ET.Element:
    root = ET.parse(path).getroot()
    found = [p for p in root.iterfind(".//d:participant", NS)
             if p.get("is_default_profile") == "true"]
    assert len(found) == 1, ET.tostring(root)
    return found[0]


def _properties(participant: ET.Element) -> dict[str, str | None]:
    return {p.findtext("d:name", namespaces=NS) or "": p.findtext("d:value", namespaces=NS)
            for p in participant.iterfind(".//d:property", NS)}


@pytest.mark.parametrize("intra", [True, False])
def test_a_process_without_a_profile_gets_the_big_shm_segment(
        monkeypatch: pytest.MonkeyPatch, intra: bool) -> None:
    monkeypatch.delenv("FASTDDS_BUILTIN_TRANSPORTS", raising=False)
    path = process_profile(None, intra_process=intra)
    assert path is not None and is_own_profile(str(path))
    root = ET.parse(path).getroot()
    shm = [t for t in root.iterfind(".//d:transport_descriptor", NS)
           if t.findtext("d:type", namespaces=NS) == "SHM"]
    assert [t.findtext("d:segment_size", namespaces=NS) for t in shm] == [str(SHM_SEGMENT_BYTES)]
    udp = [t for t in root.iterfind(".//d:transport_descriptor", NS)
           if t.findtext("d:type", namespaces=NS) == "UDPv4"]
    # localhost discovery reaches every participant id of the domain, not rmw's 0 to 31
    assert [t.findtext("d:maxInitialPeersRange", namespaces=NS) for t in udp] == [
        str(DISCOVERED_IDS)]
    participant = _participant(path)
    ids = {t.text for t in root.iterfind(".//d:transport_descriptor/d:transport_id", NS)}
    used = {t.text for t in participant.iterfind(".//d:userTransports/d:transport_id", NS)}
    assert used == ids and len(ids) == 2  # shared memory and UDPv4, both declared
    assert participant.findtext(".//d:useBuiltinTransports", namespaces=NS) == "false"
    assert ("fastdds.ignore_local_endpoints" in _properties(participant)) is intra
    assert participant.find(".//d:participantID", NS) is None  # Fast DDS picks it
    # one file per content, rewritten the same
    assert process_profile(None, intra_process=intra) == path


def test_the_supervisors_pool_of_ids_grows_with_its_processes_where_discovery_reaches() -> None:
    own = str(process_profile(None, intra_process=True))
    for env in ({}, {"FASTRTPS_DEFAULT_PROFILES_FILE": own}):
        assert supervised_ids(3, env) == range(8, 32)  # 24 at least
        assert supervised_ids(12, env) == range(8, 36)  # one per process, 16 spare
        assert supervised_ids(55, env) == range(8, 79)  # a 4v4 one process per node
        assert supervised_ids(500, env) == range(8, DISCOVERED_IDS)
    # transports not of this module: rmw_fastrtps's localhost discovery reaches 0 to 31
    users = localhost_profile()  # the team hosts' loopback-only profile
    for env in ({"FASTRTPS_DEFAULT_PROFILES_FILE": str(users)},
                {"FASTDDS_DEFAULT_PROFILES_FILE": str(users)},
                {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}):
        assert supervised_ids(55, env) == range(8, 32), env


def test_builtin_transports_of_the_environment_are_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")  # as on the venue's hosts
    assert process_profile(None, intra_process=False) is None
    path = process_profile(None, intra_process=True)
    assert path is not None and is_own_profile(str(path))
    assert ET.parse(path).getroot().find(".//d:transport_descriptor", NS) is None
    assert _properties(_participant(path)) == {"fastdds.ignore_local_endpoints": "true"}


def test_a_users_profile_keeps_its_transports() -> None:
    user = str(localhost_profile())
    assert process_profile(user, intra_process=False) is None  # the user's file as it is
    path = process_profile(user, intra_process=True)
    assert path is not None and not is_own_profile(str(path))
    participant = _participant(path)
    assert participant.get("profile_name") == "omni_localhost_only"
    used = [t.text for t in participant.iterfind(".//d:userTransports/d:transport_id", NS)]
    assert used == ["loopback_udp"]
    assert _properties(participant) == {"fastdds.ignore_local_endpoints": "true"}


def test_a_users_profile_that_cannot_be_read_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<dds><profiles>")
    with pytest.raises(ValueError, match=r"bad\.xml"):
        process_profile(str(bad), intra_process=True)
    with pytest.raises(ValueError, match=r"missing\.xml"):
        process_profile(str(tmp_path / "missing.xml"), intra_process=True)
    no_profiles = tmp_path / "empty.xml"
    no_profiles.write_text('<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"/>')
    with pytest.raises(ValueError, match="no <profiles>"):
        process_profile(str(no_profiles), intra_process=True)
    assert not is_own_profile(str(bad))


def test_a_restarted_process_gets_its_participant_id_in_every_case(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("FASTDDS_BUILTIN_TRANSPORTS", raising=False)
    own = process_profile(None, intra_process=False, participant_id=61)
    user = process_profile(str(localhost_profile()), intra_process=False, participant_id=62)
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    builtin = process_profile(None, intra_process=False, participant_id=63)
    for path, expected in ((own, "61"), (user, "62"), (builtin, "63")):
        assert path is not None
        participant = _participant(path)
        assert [e.text for e in participant.iterfind(".//d:participantID", NS)] == [expected]
    # the user's profile keeps its transports and gets no property it did not ask for
    assert user is not None
    assert [t.text for t in _participant(user).iterfind(".//d:transport_id", NS)] == \
        ["loopback_udp"]
    assert _properties(_participant(user)) == {}


@pytest.mark.parametrize(("text", "expected"), [("", None), (" 60 ", 60), ("0", 0),
                                                ("119", 119)])
def test_the_participant_id_of_the_environment(monkeypatch: pytest.MonkeyPatch, text: str,
                                               expected: int | None) -> None:
    monkeypatch.setenv(PARTICIPANT_ID_VAR, text)
    assert participant_id_from_env() == expected


@pytest.mark.parametrize("text", ["120", "-1", "sixty", "6.0", "nan"])
def test_a_participant_id_out_of_range_is_refused(monkeypatch: pytest.MonkeyPatch,
                                                  text: str) -> None:
    monkeypatch.setenv(PARTICIPANT_ID_VAR, text)
    with pytest.raises(ValueError, match="0 to 119"):
        participant_id_from_env()


def test_only_segments_without_a_living_owner_are_removed(tmp_path: Path) -> None:
    def segment(name: str, age: float) -> Path:
        (tmp_path / name).write_bytes(b"\0" * 64)
        lock = tmp_path / f"{name}_el"
        lock.touch()
        old = time.time() - age
        os.utime(lock, (old, old))
        return lock

    dead = segment("fastrtps_00000000000000aa", 60.0)
    young = segment("fastrtps_00000000000000bb", 1.0)  # its owner may not have locked it yet
    alive = segment("fastrtps_00000000000000cc", 60.0)
    port = tmp_path / "fastrtps_port7411_el"  # ports are Fast DDS's business
    port.touch()
    os.utime(port, (time.time() - 60.0,) * 2)
    other = tmp_path / "unrelated_el"
    other.touch()
    owner = os.open(alive, os.O_RDONLY)  # the owner holds its lock file locked while it lives
    try:
        fcntl.flock(owner, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert remove_dead_segments(str(tmp_path)) == 1
    finally:
        os.close(owner)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert not dead.exists() and not (tmp_path / "fastrtps_00000000000000aa").exists(), left
    assert young.exists() and alive.exists() and port.exists() and other.exists(), left
    assert (tmp_path / "fastrtps_00000000000000cc").exists(), left
    # its owner gone (the lock released), the next sweep takes it
    assert remove_dead_segments(str(tmp_path)) == 1
    assert not alive.exists()
    assert remove_dead_segments(str(tmp_path / "missing")) == 0
