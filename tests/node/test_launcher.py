"""The launcher in each grouping: processes restarted after SIGKILL, all gone after SIGINT; a
real robot's stack on its (emulated) motor board with ``--board``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import JointState

from motor_board.emulator import BoardEmulator, PtyBoard
from omni_runtime.dds_profile import FIRST_SUPERVISED_ID, PARTICIPANT_ID_VAR
from omni_runtime.node import sec_to_stamp
from omni_runtime.process import EXIT_BAD_CONFIG, NodeSpec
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
                         [("per-robot", 1), ("per-team", 1), ("per-node", 2), ("single", 1)])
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
        segment = _wait(lambda: _own_segment(victim), 10.0, "the victim's DDS segment")
        if processes > 1:  # the supervisor removes a dead process's segment of 10 s or more
            lock = segment.with_name(f"{segment.name}_el")
            _wait(lambda: time.time() - lock.stat().st_mtime > 10.5, 30.0,
                  "the victim's segment 10 s old")
        os.kill(victim, signal.SIGKILL)
        again = _wait(lambda: (c := _children(launcher.pid)) and len(c) == processes
                      and victim not in c and c, 20.0, "the killed process to be restarted")
        assert set(again) - set(first), "no new process was started"
        if processes > 1:  # its shared-memory segment went with it (dds_profile)
            assert not segment.exists(), segment
        _chain_works(ros, pub, inbox, 2.0)  # the restarted process does its work
        # the first processes took the supervisor's first participant ids, the restarted one
        # the next, not its predecessor's (omni_runtime.dds_profile): seen by its own
        # shared-memory port of user traffic (_user_port)
        (restarted,) = set(again) - set(first)
        port = _user_port(env, FIRST_SUPERVISED_ID + processes)
        maps = Path(f"/proc/{restarted}/maps").read_text()
        assert f"fastrtps_port{port}" in maps, (port, sorted(set(
            m.rsplit("/", 1)[-1] for m in maps.split() if "fastrtps_port" in m)))

        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(timeout=20) == 0
        for pid in again:
            assert not Path(f"/proc/{pid}").exists() or _is_zombie(pid), f"{pid} still runs"
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()


def test_processes_of_participant_ids_beyond_31_find_each_other(ros: RosHarness,
                                                                  tmp_path: Path) -> None:
    """The encoder relay and the pose relay, each in its own process, of participant ids 100
    and 101: the chain works only if those two discover each other, which rmw_fastrtps's
    localhost discovery alone (ids 0 to 31) does not do (a 4v4 one process per node has about
    55 processes; omni_runtime.dds_profile)."""
    from omni_bringup.launcher import write_plan

    env = ros.env()
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env.get('PYTHONPATH', '')}"
    procs: dict[int, subprocess.Popen[bytes]] = {}  # participant id -> its process
    try:
        for pid, cls in ((100, "EncoderRelay"), (101, "PoseRelay")):
            plan = write_plan(tmp_path / f"{cls}.yaml", cls,
                              [NodeSpec(f"bench.lockstep_chain:{cls}", cls.lower(), NS)])
            procs[pid] = subprocess.Popen(
                [sys.executable, "-m", "omni_runtime", "--plan", str(plan), "--group", cls],
                env={**env, PARTICIPANT_ID_VAR: str(pid)}, cwd=ROOT)
        pub = ros.publisher(JointState, f"{NS}/joint_states")
        inbox = ros.subscribe(PoseWithCovarianceStamped, f"{NS}/pose")
        _chain_works(ros, pub, inbox, 1.0)
        for pid, proc in procs.items():  # on the ids asked for: their user traffic ports
            port = _user_port(env, pid)
            assert f"fastrtps_port{port}" in Path(f"/proc/{proc.pid}/maps").read_text()
    finally:
        for proc in procs.values():
            proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def _user_port(env: dict[str, str], participant_id: int) -> int:
    """The shared-memory port of a participant's user traffic: 7400 + 250 x domain + 11 +
    2 x id."""
    return 7411 + 250 * int(env["ROS_DOMAIN_ID"]) + 2 * participant_id


def _own_segment(pid: int) -> Path | None:
    """The Fast DDS shared-memory segment of ``pid``: the one whose lock file it holds."""
    inodes = set()
    for line in Path("/proc/locks").read_text().splitlines():
        fields = line.split()
        if len(fields) > 5 and fields[1] == "FLOCK" and fields[4] == str(pid):
            inodes.add(int(fields[5].rsplit(":", 1)[1]))
    for lock in Path("/dev/shm").glob("fastrtps_*_el"):
        if "port" not in lock.name and lock.exists() and lock.stat().st_ino in inodes:
            return lock.with_name(lock.name.removesuffix("_el"))
    return None


def _is_zombie(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rindex(")") + 2] == "Z"


def test_launcher_runs_a_real_robot_stack_on_its_board(ros: RosHarness, tmp_path: Path) -> None:
    server = PtyBoard(BoardEmulator(), tmp_path / "board")
    thread = threading.Thread(target=server.serve, daemon=True)
    thread.start()
    launcher = subprocess.Popen(
        [sys.executable, "-m", "omni_bringup.launcher", "--board", str(server.link),
         "--namespace", NS, "--start", "1.0", "-2.0", "0.5"], env=ros.env(), cwd=ROOT)
    try:
        poses = ros.subscribe(PoseWithCovarianceStamped, f"{NS}/pose")
        poses.wait_count(5, timeout=30.0)
        # localization on the board's encoders from --start; control answers every pose
        p = poses.messages[-1].pose.pose.position
        assert (p.x, p.y) == pytest.approx((1.0, -2.0), abs=1e-3)
        _wait(lambda: any(flags == 0 for _t, _u, flags in list(server.board.received)), 20.0,
              "control's commands at the board")
        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(timeout=20) == 0
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        server.close()
        thread.join(timeout=2.0)


def test_launcher_refuses_a_plan_and_a_board_together(tmp_path: Path) -> None:
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({"nodes": []}))
    for args in ([str(plan), "--board", "/dev/null"], [], ["--board", "/dev/null",
                                                          "--namespace", "/nobody"]):
        proc = subprocess.run([sys.executable, "-m", "omni_bringup.launcher", *args], cwd=ROOT,
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == EXIT_BAD_CONFIG, (args, proc.stderr)
        assert "omni-launch:" in proc.stderr


def test_batch_this_thread_covers_the_threads_it_starts_and_is_undone() -> None:
    from omni_bringup.launcher import batch_this_thread

    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    seen: list[int] = []
    restore = batch_this_thread()
    try:
        assert os.sched_getscheduler(0) == os.SCHED_BATCH
        thread = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0)))
        thread.start()
        thread.join()
    finally:
        restore()
    assert seen == [os.SCHED_BATCH]  # a thread made meanwhile (as DDS's are) inherits it
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    late = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0)))
    late.start()
    late.join()
    assert seen == [os.SCHED_BATCH, os.SCHED_OTHER]


@pytest.mark.parametrize("batch", [True, False])
def test_supervisor_runs_its_processes_under_sched_batch_on_request(
        ros: RosHarness, batch: bool) -> None:
    from omni_bringup.launcher import Supervisor

    supervisor = Supervisor({"cyan/r1": [NodeSpec("omni_kinematics.node:OdometryNode",
                                                   "odometry", NS)]},
                            env=ros.env(), restart=False, batch=batch, log=lambda m: None)
    supervisor.start()
    try:
        (child,) = supervisor.children
        assert child.proc is not None
        policy = os.sched_getscheduler(child.proc.pid)
        assert policy == (os.SCHED_BATCH if batch else os.SCHED_OTHER), policy
        # and the process works under it: its node comes up
        ros.wait_for_publishers(f"{NS}/odom", timeout=20.0)
    finally:
        supervisor.stop()
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the test's own process untouched
