"""The launcher in each grouping: processes restarted after SIGKILL, all gone after SIGINT."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import JointState

from omni_runtime.node import sec_to_stamp
from omni_runtime.testing import RosHarness

ROOT = Path(__file__).resolve().parents[2]
NS = "/cyan/r1"


def _children(pid: int) -> dict[int, str]:
    """Live child processes of ``pid``: pid -> command line."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out[int(entry.name)] = cmdline
    return out


def _wait(condition: Any, timeout: float, what: str) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def _chain_works(ros: RosHarness, pub: Any, inbox: Any, t: float) -> None:
    """Encoders in -> odometry -> pose relay -> poses stamped at or after ``t`` come back.

    Samples are resent with newer stamps until one makes it through: the first ones after a
    (re)start can go out before discovery has matched the new publisher.
    """
    start = len(inbox.messages)
    end = time.monotonic() + 20.0
    k = 0
    while not any(m.header.stamp.sec >= int(t) for m in inbox.messages[start:]):
        if time.monotonic() > end:
            raise AssertionError(f"no pose for the encoder samples from t={t}")
        msg = JointState(name=["odo1", "odo2", "odo3"], position=list(np.full(3, t + k)))
        msg.header.stamp = sec_to_stamp(t + 0.01 * k)
        pub.publish(msg)
        k += 1
        ros.spin_for(0.2)


@pytest.mark.parametrize(("grouping", "processes"),
                         [("per-robot", 1), ("per-node", 2), ("single", 1)])
def test_launcher_restarts_and_stops(ros: RosHarness, tmp_path: Path, grouping: str,
                                     processes: int) -> None:
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({"nodes": [
        {"cls": "odometry", "name": "odometry", "namespace": NS, "group": "cyan/r1",
         "parameters": {"publish_tf": False}},
        {"cls": "bench.lockstep_chain:PoseRelay", "name": "localization", "namespace": NS,
         "group": "cyan/r1"},
    ]}))
    env = ros.env()
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env.get('PYTHONPATH', '')}"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "omni_bringup.launcher", str(plan), "--grouping", grouping],
        env=env, cwd=ROOT)
    try:
        first = _wait(lambda: (c := _children(launcher.pid)) and len(c) == processes and c,
                      20.0, f"{processes} processes")
        pub = ros.publisher(JointState, f"{NS}/joint_states")
        inbox = ros.subscribe(PoseWithCovarianceStamped, f"{NS}/pose")
        _chain_works(ros, pub, inbox, 1.0)

        victim = min(first)
        os.kill(victim, signal.SIGKILL)
        again = _wait(lambda: (c := _children(launcher.pid)) and len(c) == processes
                      and victim not in c and c, 20.0, "the killed process to be restarted")
        assert set(again) - set(first), "no new process was started"
        _chain_works(ros, pub, inbox, 2.0)  # the restarted process does its work

        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(timeout=20) == 0
        for pid in again:
            assert not Path(f"/proc/{pid}").exists() or _is_zombie(pid), f"{pid} still runs"
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()


def _is_zombie(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rindex(")") + 2] == "Z"
