"""Process faults (issue 9): SIGKILL each kind of process of a running lockstep match in turn.

A short lockstep match, one node per process (``per-node`` grouping, built from
:mod:`omni_bringup.stack` and the launcher's :class:`~omni_bringup.launcher.Supervisor`): the
pybullet sim with the referee, cyan r1's whole stack (vision, odometry, localization, control,
kicker, Role Engine), cyan's world model and AI Core, and the recorder. One process after
another is killed with SIGKILL, each node kind once, the sim first (it is
the world: the restarted one starts the match over at t = 0, and the robot's nodes must follow
the jump back).
Checked for each:

* the supervisor restarts it within 2 s of its death;
* the match goes on: sim time keeps advancing, and the match ends at its duration;
* when the process was on the control path (odometry, localization, control) the sim's watchdog
  zeroed r1's voltages while it was down (``/diagnostics`` of ``/sim``, key ``zeroed``),
  wherever the sim went on for more than ``WATCHDOG`` of sim time without r1's answer; at
  least one of the three kills must have done so. Seen once in CI: the sim published nothing
  for 2.4 wall s from the localization kill on (its once-a-second diagnostics too), and the
  restarted localization answered the first tick after it, so no tick went unanswered long
  enough. Holding the sim's time is what the watchdog is for, so that run was right and the
  test wrong to demand a zeroing;
* the restarted node works again: its output topic flows from the new process; a restarted
  world model or AI Core re-publishes its (latched) state from the next reports;
* the recorder, never killed, lost no message: on every topic of one publisher at a time each
  publisher's sequence numbers are gapless (but for a restarted publisher's first ``DISCOVERY``
  seconds: seen, a restarted Role Engine's goals 2 and 3 went out before its match with the
  recorder was complete), and the ground truth has every tick of both the killed sim's
  timeline and the restarted one's.

The vision kill used to be left out: its restarted process sometimes never got an image (no
observations within 60 s; 1 to 3 runs of 5 in earlier sessions). Two Fast DDS shared-memory
faults were behind it: the simulator's 512 kiB segment, which a killed reader's lost buffers
filled, and a restarted process on its predecessor's port. Every process now has a 16 MiB
segment, and the supervisor gives each process a participant id of its own
(:mod:`omni_runtime.dds_profile`, which says what was measured).

The recording is a match's (:func:`omni_bringup.match.image_topics` left out, as omni-match
does). Found, open: around one of the kills the raw image stream (240 x 240 rgb8 at 30 Hz, the
only large messages) stops reaching the recorder for about 3 s (seen: 87 images lost in one of
three runs, every other topic complete); the earlier ~2 s losses on other shallow streams were
not seen again. The likely cause, the segment a killed reader's buffers filled, is the one
fixed above.
"""

from __future__ import annotations

import functools
import os
import signal
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from omni_msgs.msg import (
    KickerState,
    LocalWorld,
    MotionGoal,
    MotorVoltages,
    RoleAssignment,
    TeamWorldModel,
    VisionObservations,
)
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock

from omni_bringup.launcher import Supervisor, group_nodes
from omni_bringup.match import image_topics
from omni_bringup.recorder import recorder_spec
from omni_bringup.stack import robot_stack, sim_spec, team_stack
from omni_runtime import qos
from omni_runtime.node import stamp_to_sec
from omni_runtime.testing import RosHarness

NS = "/cyan/r1"
START = (-2.0, 0.0, 0.0)
#: sim s the match goes on after the last kill: the sim runs without an end until then, and the
#: test sets its ``duration`` at run time, so a quick machine (much sim time per restart) and
#: a loaded one (little) both see every kill inside the match (with a fixed 25 s a quiet
#: machine reached the end before the vision kill)
AFTER_KILLS = 5.0
#: wall s: a restarted publisher's gaps this soon after its first recorded message are
#: discovery (it published before its match with the recorder was complete), not losses
DISCOVERY = 2.0
SIM_KILL_AT = 2.5  # sim s: killed first, a jump back of more than StampOrder's 1 s
#: wall s: the least time between a killed publisher's last message and its successor's first
#: (the supervisor's back-off is 0.2 s)
RESTART = 0.2
#: wall ns (the recorder's clock) of every SIGKILL of the test
KILLED_AT: list[int] = []
#: kind -> (process name in per-node grouping, a topic its node publishes, message type,
#: on the control path); the Role Engine's and AI Core's topics are latched: a restarted one
#: publishes its first goal or assignment before it has discovered the test's subscriber
KILLS: dict[str, tuple[str, str, Any, bool]] = {
    "vision": ("cyan/r1/vision", f"{NS}/observations", VisionObservations, False),
    "kicker": ("cyan/r1/kicker", f"{NS}/kicker_status", KickerState, False),
    "role_engine": ("cyan/r1/role_engine", f"{NS}/motion_goal", MotionGoal, False),
    "world_model": ("cyan/world_model", "/cyan/team_world_model", TeamWorldModel, False),
    "ai_core": ("cyan/ai_core", "/cyan/role_assignment", RoleAssignment, False),
    "odometry": ("cyan/r1/odometry", f"{NS}/odom", Odometry, True),
    "localization": ("cyan/r1/localization", f"{NS}/local_world", LocalWorld, True),
    "control": ("cyan/r1/control", f"{NS}/motor_voltages", MotorVoltages, True),
}
#: topics several processes publish at once (sequence numbers interleave): not checked per run
_SHARED = {"/diagnostics", "/rosout", "/parameter_events"}


#: sim s without r1's voltages before the sim zeroes them: two ticks
WATCHDOG = 0.02
DT = 0.01  # sim s per tick


def _specs(path: Path) -> list[Any]:
    """The match. A silent robot's tick closes after ``lockstep_timeout`` = 0.1 wall s and
    the watchdog zeroes it after ``WATCHDOG`` sim s (two such ticks, about 0.25 wall s):
    sooner than any process comes back (the supervisor's 0.2 s back-off, then a Python
    start of 0.5 s and more)."""
    specs = [sim_spec([NS], [START], 3, ball=[0.0, 0.0], markers_rate=0.0, duration=0.0,
                      half_length=3600.0, lockstep_timeout=0.1, watchdog=WATCHDOG)]
    specs += robot_stack(NS, START, play=True)
    specs += team_stack("cyan", ["r1"])
    specs.append(recorder_spec(str(path), exclude=image_topics([NS]),
                               metadata={"test": "faults"}))
    return specs


def _sequence_gaps(path: Path, kills: Sequence[int] = ()) -> tuple[
        dict[str, list[str]], dict[str, int], dict[str, int], list[int]]:
    """Per topic: the gaps in its publishers' sequence runs, the number of runs, message
    counts; the ground truth's ticks. A new run starts where the number falls (a restarted
    publisher), or where it jumps across one of the ``kills`` (wall ns) with at least
    ``RESTART`` s between the two messages: a restarted publisher whose first messages all went
    out before the recorder had discovered it (seen: a kicker's first recorded status was its
    82nd, after its predecessor's 77th)."""
    from omni_msgs.msg import GroundTruth
    from rclpy.serialization import deserialize_message

    last: dict[str, int] = {}
    last_time: dict[str, int] = {}
    run_start: dict[str, int] = {}
    discovery: dict[str, list[str]] = defaultdict(list)
    gaps: dict[str, list[str]] = defaultdict(list)
    counts: dict[str, int] = defaultdict(int)
    runs: dict[str, int] = defaultdict(int)
    ticks = []
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] += 1
            if topic == "/sim/ground_truth":
                ticks.append(deserialize_message(message.data, GroundTruth).tick)
            if topic in _SHARED:
                continue
            prev = last.get(topic)
            before = last_time.get(topic, 0)
            last_time[topic] = message.log_time
            across_kill = (message.log_time - before >= RESTART * 1e9
                           and any(before < k < message.log_time for k in kills))
            if prev is None or message.sequence < prev or (
                    message.sequence > prev + 1 and across_kill):
                runs[topic] += 1
                run_start[topic] = message.log_time
            elif message.sequence > prev + 1:
                gap = f"{prev} -> {message.sequence}"
                # a restarted publisher's first messages can go out before its match with the
                # recorder is complete (DDS delivers those only through a latched history):
                # not the recorder's loss, reported apart
                if runs[topic] > 1 and message.log_time - run_start[topic] < DISCOVERY * 1e9:
                    discovery[topic].append(gap)
                else:
                    gaps[topic].append(gap)
            last[topic] = message.sequence
    print(f"\ngaps at a restarted publisher's start (discovery): {dict(discovery)}")
    return gaps, runs, counts, ticks


def _arrived(times: list[float], _msg: Any) -> None:
    times.append(time.monotonic())


def _flows(watched: dict[str, list[float]], since: float) -> str:
    """For a failure's message: per watched topic, how many messages came after ``since``
    (wall) and how long ago the last one came."""
    now = time.monotonic()
    return "; ".join(f"{topic} {sum(a > since for a in times)} since, last "
                     f"{now - times[-1]:.1f} s ago" if times else f"{topic} none"
                     for topic, times in sorted(watched.items()))


def _kill(kind: str, child: Any, topic: str, control_path: bool, spin: Any, clock: list[float],
          watched: dict[str, list[float]], zeroed: list[tuple[float, bool]],
          voltages: list[tuple[float, float]], log: list[str]) -> tuple[str, bool]:
    """SIGKILL ``child``'s process and check what the module docstring says; a report line,
    and whether the watchdog had to zero r1 (the sim went on without its answer).
    ``watched``: arrival times per topic of every kind's output (``topic`` is ``child``'s)."""
    arrivals = watched[topic]
    sim_at_kill = clock[0]
    killed, restarted = _sigkill(kind, child, spin, log)
    # the new process's node works: its output flows again (else: which of the others stopped)
    assert spin(60.0, lambda: any(a > restarted for a in arrivals)), \
        f"{kind}: nothing on {topic} after the restart (sim at {clock[0]:.2f} s); " \
        f"after the restart: {_flows(watched, restarted)}; launcher: {log[-6:]}"
    back = min(a for a in arrivals if a > restarted)
    line = (f"{kind}: restarted {restarted - killed:.2f} s after SIGKILL, output again after "
            f"{back - killed:.2f} s, sim {sim_at_kill:.1f} -> {clock[0]:.1f} s")
    tripped = False
    if control_path:  # r1's voltages were zeroed meanwhile, and released once it was back
        assert spin(60.0, lambda: any(w > restarted for w, _t in voltages)), \
            f"{kind}: no voltages after the restart"
        # in order of arrival: the last answer before the kill, the first after the restart
        before = [t for w, t in voltages if w < killed][-1]
        after = next(t for w, t in voltages if w > restarted)
        silent = after - before - DT  # sim s the sim went on without r1's answer
        tripped = silent > WATCHDOG + DT
        if tripped:
            assert any(z for w, z in zeroed if w >= killed), \
                f"{kind} down {silent:.2f} s of sim time: the watchdog did not zero {NS} " \
                f"({zeroed[-5:]})"
            assert spin(20.0, lambda: any(not z for w, z in zeroed if w > back)), \
                f"{kind} back: {NS} still zeroed"
        line += f", r1 unanswered {silent:.2f} s of sim time" + (", zeroed" if tripped else "")
    assert clock[0] > sim_at_kill, f"the match stopped after {kind} was killed"
    return line, tripped


def _sigkill(kind: str, child: Any, spin: Any, log: list[str]) -> tuple[float, float]:
    """SIGKILL ``child``'s process; wait for the supervisor's restart, which must come within
    2 s. Returns the wall times of the kill and of the restart."""
    assert child.proc is not None
    pid = child.proc.pid
    killed = time.monotonic()
    KILLED_AT.append(time.time_ns())
    os.kill(pid, signal.SIGKILL)
    assert spin(10.0, lambda: child.restarts > 0 and child.proc is not None
                and child.proc.pid != pid), f"{kind} not restarted: {log[-5:]}"
    restarted = float(child.started)
    assert restarted - killed <= 2.0, f"{kind} restarted after {restarted - killed:.2f} s"
    return killed, restarted


def _kill_sim(child: Any, spin: Any, clock: list[float], voltages: list[tuple[float, float]],
              log: list[str]) -> str:
    """SIGKILL the simulator: it is the world, so the restarted one starts the match over at
    t = 0; the robot's nodes see their input stamps jump back, restart their filters and
    answer the new timeline (voltages stamped in it reach the new sim)."""
    sim_at_kill = clock[0]
    killed, restarted = _sigkill("sim", child, spin, log)
    assert spin(120.0, lambda: any(w > restarted and t < sim_at_kill - 1.0
                                   for w, t in voltages)), \
        f"no voltages in the new timeline (sim at {clock[0]:.2f} s): {log[-5:]}"
    back = min(w for w, t in voltages if w > restarted and t < sim_at_kill - 1.0)
    return (f"sim: restarted {restarted - killed:.2f} s after SIGKILL at {sim_at_kill:.1f} s "
            f"sim, r1 answering the new timeline after {back - killed:.2f} s")


@pytest.mark.timeout(600)  # measured: 114-137 s on 2 cores shared with five other sessions
def test_sigkill_each_process_kind_in_a_running_match(ros: RosHarness, tmp_path: Path) -> None:
    recording = tmp_path / "faults.mcap"
    KILLED_AT.clear()
    log: list[str] = []
    supervisor = Supervisor(group_nodes(_specs(recording), "per-node"), env=ros.env(),
                            restart=True, log=log.append)
    children = {c.name: c for c in supervisor.children}
    for name, *_ in KILLS.values():
        assert name in children, (name, sorted(children))
    clock: list[float] = [0.0]

    def on_clock(msg: Any) -> None:
        clock[0] = stamp_to_sec(msg.clock)

    ros.io.create_subscription(Clock, "/clock", on_clock, qos.SENSOR)
    zeroed: list[tuple[float, bool]] = []  # (wall, r1 zeroed) as /sim reports it

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name == "/sim":
                value = next((kv.value for kv in s.values if kv.key == "zeroed"), "")
                zeroed.append((time.monotonic(), NS in value.split(",")))

    ros.io.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos.STATE)
    voltages: list[tuple[float, float]] = []  # (wall, stamp) of r1's commands

    def on_voltages(msg: Any) -> None:
        voltages.append((time.monotonic(), stamp_to_sec(msg.header.stamp)))

    ros.io.create_subscription(MotorVoltages, f"{NS}/motor_voltages", on_voltages, qos.COMMAND)
    arrivals: dict[str, list[float]] = defaultdict(list)
    for _name, topic, msg_type, _path in KILLS.values():
        ros.io.create_subscription(
            msg_type, topic, functools.partial(_arrived, arrivals[topic]),
            qos.LATCHED if msg_type in (RoleAssignment, MotionGoal) else qos.STATE)
    report = []

    def spin(seconds: float, until: Any = None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ros.spin_once(0.02)
            supervisor.poll()
            if until is not None and until():
                return True
        return until is None

    supervisor.start()
    try:
        assert spin(180.0, lambda: clock[0] > SIM_KILL_AT), f"the match did not start: {log}"
        report.append(_kill_sim(children["sim"], spin, clock, voltages, log))
        trips = 0
        for kind, (name, topic, _type, control_path) in KILLS.items():
            line, tripped = _kill(kind, children[name], topic, control_path, spin, clock,
                                  arrivals, zeroed, voltages, log)
            report.append(line)
            trips += tripped
            spin(1.0)
        # the watchdog's zeroing was checked at least once (every run so far: at all three)
        assert trips >= 1, report
        end = round(clock[0] + AFTER_KILLS, 2)
        future = AsyncParameterClient(ros.io, "/sim").set_parameters(
            [Parameter("duration", value=end)])
        assert spin(30.0, future.done), "the sim did not answer set_parameters"
        assert all(r.successful for r in future.result().results), future.result()
        assert spin(300.0, lambda: clock[0] >= end - 0.011), \
            f"the match did not reach {end} s: at {clock[0]:.2f} s"
        spin(1.5)  # the recorder takes the last messages
    finally:
        supervisor.stop()
    print("\n" + "\n".join(report))
    assert supervisor.failed is None, supervisor.failed

    gaps, runs, counts, ticks = _sequence_gaps(recording, KILLED_AT)
    assert not gaps, f"the recorder lost messages: {dict(gaps)}"
    # the sequence numbers are the publishers' own: a killed one's successor starts over
    assert runs["/clock"] == 2 and runs[f"{NS}/odom"] == 2 and runs[f"{NS}/motor_voltages"] == 2, \
        dict(runs)
    # two timelines, the killed sim's and the restarted one's: each has every tick
    cut = next(i for i in range(1, len(ticks)) if ticks[i] < ticks[i - 1])
    first, second = ticks[:cut], ticks[cut:]
    assert first == list(range(first[0], first[0] + len(first))), first[:5]
    # the restarted sim's first ticks can go out before the recorder has discovered it (seen
    # once in a fresh clone: its first recorded tick was 2), as for any restarted publisher
    assert second == list(range(second[0], second[0] + len(second))), second[:5]
    assert second[0] <= DISCOVERY * 100, second[:5]  # ticks at 100 Hz
    assert second[-1] >= round(end * 100) - 1, second[-3:]
    for _name, topic, _type, _path in KILLS.values():
        assert counts.get(topic, 0) > 0, (topic, sorted(counts))
