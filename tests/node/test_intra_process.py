"""Intra-process delivery (omni_runtime.intra) in a real process of three nodes: each local message
arrives exactly once, messages from other processes still arrive, readers elsewhere still get the
local ones, latched state reaches a late local subscriber, a raw subscription gets bytes (the
message itself from a local publisher where it asks for that), and match counts include the local
peers; also under a Fast DDS profile of the user's (the team hosts' loopback-only one), which is
kept. The process's shared-memory segment is omni_runtime.dds_profile's, whether intra-process
delivery is on or off, and a user's profile keeps its own transports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from std_msgs.msg import String, UInt32

from omni_runtime import qos
from omni_runtime.dds_profile import SHM_SEGMENT_BYTES
from omni_runtime.testing import RosHarness
from team_link.core import localhost_profile

PAIR = Path(__file__).with_name("intra_pair.py")


def _run(ros: RosHarness, env: dict[str, str]) -> dict[str, Any]:
    data = ros.subscribe(UInt32, "/intra/data", qos.STREAM)  # deep: nothing lost under load
    reports = ros.subscribe(String, "/intra/report", qos.LATCHED)
    proc = subprocess.Popen([sys.executable, str(PAIR)], env=env)
    try:
        pub = ros.publisher(UInt32, "/intra/data")
        # the sink's three subscriptions and our own inbox
        ros.wait_for_subscribers(pub, count=4, timeout=20.0)
        # and the sink has matched us too (a writer can see its reader before the reader sees
        # it, and then the first messages are lost)
        reports.wait(lambda m: json.loads(m.data)["publishers_seen"] == 2,
                     what="the sink matching the test's publisher", timeout=20.0)
        for k in range(1001, 1051):
            pub.publish(UInt32(data=k))
            ros.spin_for(0.005)
        data.wait(lambda m: m.data == 300, what="the source's last message", timeout=30.0)
        try:
            last = reports.wait(lambda m: json.loads(m.data)["own"] >= 300
                                and json.loads(m.data)["from_test"] >= 50
                                and json.loads(m.data)["late_latched"]
                                and all(sum(c.values()) >= 350
                                        for c in json.loads(m.data)["raw"].values()),
                                what="a report with everything in", timeout=30.0)
        except AssertionError as err:
            got = reports.messages[-1].data if reports.messages else "no report"
            raise AssertionError(f"{err}; the last report: {got}") from None
        report: dict[str, Any] = json.loads(last.data)
        report["remote_got"] = sorted(m.data for m in data.messages if m.data <= 300)
        return report
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.parametrize("intra", ["on", "off", "on, loopback-only profile"])
def test_each_message_arrives_once_from_either_path(ros: RosHarness, intra: str) -> None:
    env = ros.env()
    env["OMNI_INTRA_PROCESS"] = "0" if intra == "off" else "1"
    if "profile" in intra:  # as on a team host (team_link.core.localhost_profile)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(localhost_profile())
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
    report = _run(ros, env)
    assert report["intra"] is (intra != "off")
    # the environment the nodes run in is the user's again (children inherit no profile of ours)
    assert report["profile_env"] == env.get("FASTRTPS_DEFAULT_PROFILES_FILE"), report
    assert report["own"] == 300 and report["distinct_own"] == 300, report
    assert report["duplicates"] == 0, report
    assert report["from_test"] == 50, report
    assert report["latched"] == ["kept"] and report["late_latched"] == ["kept"], report
    # the source in the process and the test's publisher
    assert report["publishers_seen"] == 2, report
    # raw subscriptions: bytes, but the message itself from the process's own publisher where
    # the subscription takes it (local_messages) and delivery is intra-process
    assert report["raw"]["plain"] == {"bytes": 350}, report
    own = {"UInt32": 300, "bytes": 50} if intra != "off" else {"bytes": 350}
    assert report["raw"]["local_messages"] == own, report
    assert report["remote_got"] == list(range(1, 301))
    if "profile" in intra:  # the loopback-only profile's transport is UDP alone
        assert report["shm_segments"] == [], report
    else:  # its own segment (the test's participant, a peer, may map one of the default size)
        assert max(report["shm_segments"]) >= SHM_SEGMENT_BYTES, report
