"""``omni-match`` (``make match``): a refereed 4v4 match, its summary, PNG report and MCAP file.

By default a 45 s (sim time) 4v4 match, headless, in lockstep: the pybullet simulator with eight
omni-cameras and the referee; for every robot, in its own process, vision, odometry,
localization, control, kicker and Role Engine; for each team its world model and AI Core, both
teams on the full role table (``--magenta baseline``, or ``--opponent baseline``, for the
baseline opponent). A progress line on stderr shows sim time, score and the real-time factor.
At the end it prints the summary (score, possession, kicks, shots, passes, distance per robot,
time per role per robot: :mod:`omni_bringup.match_stats` defines them) and writes
``out/match-<seed>.png`` (:mod:`omni_bringup.report`) and ``out/match-<seed>.mcap`` (every topic
but the raw camera images, which would be ~40 MB per sim second; ``--record-images`` keeps
them). ``--full-length`` plays two halves of the referee's half length and the break.

``--matches N --jobs J`` plays seeds seed .. seed+N-1, J at a time, each its own ``omni-match``
process on its own domain id, and reports cyan's wins, draws and losses, the win rate with its
Wilson 95 % interval and the mean goal difference with its t 95 % interval.
``--foxglove PORT`` serves the match live to Foxglove (:mod:`omni_bringup.foxglove`).

``--section8`` runs instead the chapter's section 8 experiments, one per robot, each its own
process: the 1 m line, the pure rotation, the sinusoid A near the centre and the sinusoids B and
C near the field's edges, and prints the tracking figures, measured on the ground truth, beside
the chapter's. Two plants:

* ``sim`` (default): the pybullet simulator with eight omni-cameras; each robot runs the whole
  robot stack: vision -> observations, odometry, localization (arcs, flags, EKF fusion) -> pose,
  control -> voltages. This is the chapter's section 8 as it was done: the controller fed back by
  vision and odometry.
* ``model``: the dynamics model (eq. 15) with the chapter's noise model on a perfect pose
  (Fig. 6, eq. 42-43): odometry and control only.

    omni-match [--seed 1] [--duration 45] [--magenta baseline] [--json] [--foxglove 8765]
    omni-match --matches 10 --jobs 2 [--duration 45]
    omni-match --section8 [--plant sim|model] [--grouping per-robot]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import sys
import threading
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omni_bringup.launcher import GROUPINGS

__all__ = ["main"]

@dataclass
class Task:
    """One robot's experiment: namespace, start pose, goal, reference path, chapter figure."""

    ns: str
    experiment: str  # line: deviation across the (infinite) line; curves: from the curve
    start: tuple[float, float, float]
    goal: Any  # omni_msgs/MotionGoal
    path: np.ndarray  # (N, 2) reference points for the deviation measure
    heading: float | None  # reference heading for the rotation experiment
    chapter: str


def _tasks() -> list[Task]:
    from omni_msgs.msg import MotionGoal, Waypoint

    from omni_control.goals import Heading, Limits, sinusoid

    # Laid out so that no two robots' paths come within a robot diameter (pybullet collides them):
    # the three curves side by side across the centre, as in Fig. 16, the rest at the ends.
    tasks = []
    names = [f"/{team}/r{i}" for team in ("cyan", "magenta") for i in range(1, 5)]
    for k, (x, y) in enumerate(((-5.5, -1.0), (4.5, 1.0))):  # the 1 m line
        g = MotionGoal(goal_id=1, type=MotionGoal.LINE, waypoints=[Waypoint(x=x + 1.0, y=y)],
                       heading_mode=MotionGoal.HEADING_HOLD)
        tasks.append(Task(names[k], "line", (x, y, 0.0), g,
                          np.array([[-50.0, y], [50.0, y]]), None, "8 cm deviation, 4 cm final"))
    for k, (x, y) in enumerate(((-5.0, 1.5), (5.0, -1.5))):  # the pure rotation
        g = MotionGoal(goal_id=1, type=MotionGoal.POINT, waypoints=[Waypoint(x=x, y=y)],
                       heading_mode=MotionGoal.HEADING_FIXED, heading=math.pi / 2,
                       max_omega=50.0)  # a step, as the chapter's experiment
        tasks.append(Task(names[2 + k], "rotation", (x, y, 0.0), g, np.array([[x, y]]),
                          math.pi / 2, "0.03 pi rad"))
    curves = {"sinusoid A": (0.0, 0.0), "sinusoid B": (0.0, 2.9), "sinusoid C": (0.0, -2.9)}
    for k, (label, centre) in enumerate(curves.items()):
        traj = sinusoid(center=centre, wavelength=5.0, amplitude=3.5 if k == 0 else 2.0,
                        limits=Limits(v_max=1.2, a_max=1.5), heading=Heading.constant_rate(0.6))
        ts = np.linspace(0.0, traj.duration_s, 80)
        pts = [traj.fn(float(t)) for t in ts]
        g = MotionGoal(goal_id=1, type=MotionGoal.TRAJECTORY,
                       waypoints=[Waypoint(x=p[0], y=p[1], t=float(t)) for p, t in zip(pts, ts,
                                                                                      strict=True)],
                       heading_mode=MotionGoal.HEADING_CONSTANT_RATE, heading_rate=0.6)
        dense = np.array([traj.fn(float(t))[:2] for t in np.linspace(0, traj.duration_s, 2000)])
        tasks.append(Task(names[4 + k], label, (pts[0][0], pts[0][1], 0.0), g, dense, None,
                          "10-12 cm" if k == 0 else "23 cm"))
    corner = ((3.5, 2.3), (5.2, 2.3), (5.2, 3.5), (3.5, 3.5))  # a path into the corner
    g = MotionGoal(goal_id=1, type=MotionGoal.PATH, heading_mode=MotionGoal.HEADING_ALONG_PATH,
                   waypoints=[Waypoint(x=x, y=y) for x, y in corner])
    tasks.append(Task(names[7], "path", (*corner[0], 0.0), g, np.array(corner), None, "-"))
    return tasks


def _deviation(points: np.ndarray, path: np.ndarray) -> float:
    """Largest distance of ``points`` from the polyline ``path``."""
    if len(path) == 1:
        return float(np.max(np.hypot(*(points - path[0]).T)))
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(((points[:, None, :] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12),
                0.0, 1.0)
    closest = a + t[..., None] * ab
    return float(np.min(np.hypot(*(points[:, None, :] - closest).transpose(2, 0, 1)),
                        axis=1).max())


def _sim_time(truth: list[Any]) -> float:
    from omni_runtime.node import stamp_to_sec

    return stamp_to_sec(truth[-1].header.stamp) if truth else 0.0


def _specs(plant: str, tasks: Sequence[Task], seed: int) -> list[Any]:
    """Node specs of one plant: the bridge in group "sim", each robot's stack in its own group."""
    from omni_bringup.stack import robot_stack, sim_spec
    from omni_runtime.process import NodeSpec

    names, poses = [t.ns for t in tasks], [t.start for t in tasks]
    if plant == "model":
        specs = [NodeSpec("sim_bridge.model_node:ModelBridgeNode", "model_bridge", "", {
            "robots": names, "poses": [v for p in poses for v in p], "seed": seed,
            "lockstep_timeout": 2.0, "pose_noise_xy": 0.01, "pose_noise_theta": 0.01},
            group="sim")]
    else:
        specs = [sim_spec(names, poses, seed, referee=False, ball=[-3.6, -3.6],
                          markers_rate=0.0, lockstep_timeout=2.0)]
    for t in tasks:
        # the chapter's rotation experiment is a step, not a profile
        control = {"limits.alpha_max": 500.0} if t.experiment == "rotation" else None
        specs += robot_stack(t.ns, t.start, vision=plant == "sim", control=control)
    return specs


DOMAIN_CHECK = 3.0
"""Wall seconds the runner listens on its domain for another match before it starts its own
(:func:`match_on_domain`), when some DDS participant is there (:func:`domain_in_use`; on an
empty domain it does not wait). Seen: a running 4v4 match's publishers found in 0.2-1.5 s, one
idle publisher's in 0.1 s, or 2.3-2.7 s."""
NAMES_WAIT = 1.0
"""Wall seconds :func:`match_on_domain` waits for the names of the nodes it found publishing."""
#: topics a match publishes: the simulator's, the referee's and the teams'
_MATCH_TOPIC = re.compile(r"/(clock|sim/.+|referee/.+|(cyan|magenta)/.+)")


def domain_in_use(domain_id: int) -> bool | None:
    """Whether a UDP port of ``domain_id``'s range is bound on this host (and network
    namespace): every DDS participant of the domain binds some, at 7400 + 250 ``domain_id``
    + 10 + 2 ``participant`` for its discovery (the RTPS specification's port mapping, 9.6.1.1:
    PB 7400, DG 250, PG 2, d1 10; the range is DG wide). Discovery on this stack's domains is
    localhost only, so a match that shares the domain runs here. None when ``/proc/net/udp``
    cannot be read (then :func:`observer_node` listens for a match all the same). Not seen: a
    participant whose Fast DDS profile has no UDP transport at all, which binds no port."""
    low = 7400 + 250 * domain_id
    try:
        lines = [line for name in ("/proc/net/udp", "/proc/net/udp6")
                 for line in Path(name).read_text().splitlines()[1:]]
    except OSError:
        return None
    for line in lines:
        try:
            port = int(line.split()[1].rpartition(":")[2], 16)
        except (IndexError, ValueError):
            continue
        if low <= port < low + 250:
            return True
    return False


def match_on_domain(node: Any, wait: float = DOMAIN_CHECK) -> list[str]:
    """The publishers of a match's topics on ``node``'s domain that are not ``node``'s own,
    as "topic (node)", sorted, after listening for them up to ``wait`` wall seconds (the first
    ones found end the wait). Another match there would feed its clock, sensors and commands
    to this one's processes and take theirs (seen: a match started beside a running one ended
    at once, "49.6 s of sim time in 1 s", on the other's clock). Nodes that publish none of
    them (a viewer, the ros2 command line's daemon) do not count."""
    own = (node.get_namespace(), node.get_name())
    deadline = time.monotonic() + wait
    named: float | None = None  # once some are found: until when to wait for their names
    while True:
        found = [(topic, f"{info.node_namespace.rstrip('/')}/{info.node_name}")
                 for topic, _ in node.get_topic_names_and_types() if _MATCH_TOPIC.fullmatch(topic)
                 for info in node.get_publishers_info_by_topic(topic)
                 if (info.node_namespace, info.node_name) != own]
        # an endpoint can be seen before its participant's node names (rmw's "_UNKNOWN_")
        unknown = any("_NODE_NAME_UNKNOWN_" in name for _, name in found)
        now = time.monotonic()
        if found and named is None:
            named = now + NAMES_WAIT
        if (named is not None and (not unknown or now >= named)) or \
                (named is None and now >= deadline):
            return sorted(f"{topic} ({'?' if '_NODE_NAME_UNKNOWN_' in name else name})"
                          for topic, name in found)
        time.sleep(0.05)


def observer_node(domain_id: int, name: str = "match_observer", *,
                  alone: bool = True) -> tuple[Any, Any, Any]:
    """The runner's own rclpy context on ``domain_id``, its node (``name``) and a lean
    executor spinning it: (context, node, executor). No rclpy signal handlers: the runner's own
    take SIGINT and SIGTERM (main, play), before the supervisor can see a node that stopped on
    the same signal (seen: "cyan/central died").

    With ``alone`` (a runner that starts a match) it raises RuntimeError, the context shut
    down, when another match publishes on the domain (:func:`match_on_domain`, asked only when
    :func:`domain_in_use`): the runner starts no process there. Without, it joins whatever
    runs there (a bench's second node beside the match it watches)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from omni_runtime.executor import LeanExecutor

    others = alone and domain_in_use(domain_id) is not False  # before this process's own
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    node = Node(name, context=context)
    busy = match_on_domain(node) if others else []
    if busy:
        node.destroy_node()
        context.try_shutdown()
        shown = ", ".join(busy[:3]) + (f" and {len(busy) - 3} more" if len(busy) > 3 else "")
        raise RuntimeError(f"domain {domain_id} is in use by another match: {shown} publish "
                           f"there; stop it, or give this one a free --domain-id")
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    return context, node, executor


def run(plant: str, grouping: str, seed: int, domain_id: int, timeout: float,
        sim_seconds: float) -> dict[str, Any]:
    from omni_msgs.msg import GroundTruth, MotionStatus

    from omni_bringup.launcher import Supervisor, group_nodes
    from omni_runtime import qos

    tasks = _tasks()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    specs = _specs(plant, tasks, seed)
    os.environ.update(env)
    context, observer, executor = observer_node(domain_id)
    truth: list[Any] = []
    done: dict[str, float] = {}
    observer.create_subscription(GroundTruth, "/sim/ground_truth", truth.append, qos.STREAM)
    goal_pubs = {}
    for t in tasks:
        def on_status(msg: Any, ns: str = t.ns) -> None:
            if msg.status == MotionStatus.REACHED and ns not in done:
                done[ns] = _sim_time(truth)
        observer.create_subscription(MotionStatus, f"{t.ns}/motion_status", on_status, qos.STATE)
        goal_pubs[t.ns] = observer.create_publisher(type(t.goal), f"{t.ns}/motion_goal",
                                                    qos.LATCHED)
    for t in tasks:
        goal_pubs[t.ns].publish(t.goal)  # latched: the controllers get them when they start
    supervisor = Supervisor(group_nodes(specs, grouping), env=env, restart=False,
                            log=lambda m: None)
    wall0 = time.monotonic()
    supervisor.start()
    try:
        end = wall0 + timeout
        last_print = 0.0
        while (len(done) < len(tasks) and time.monotonic() < end and supervisor.failed is None
               and _sim_time(truth) < sim_seconds):
            executor.spin_once(timeout_sec=0.05)
            supervisor.poll()
            now = time.monotonic()
            if truth and now - last_print > 2.0:
                last_print = now
                print(f"  sim {_sim_time(truth):6.1f} s | wall {now - wall0:5.1f} s | "
                      f"{len(done)}/{len(tasks)} goals reached", flush=True)
        for _ in range(20):  # a last second of ground truth after the final REACHED
            executor.spin_once(timeout_sec=0.05)
    finally:
        supervisor.stop()
        observer.destroy_node()
        context.try_shutdown()
    if supervisor.failed:
        raise RuntimeError(supervisor.failed)
    wall = time.monotonic() - wall0
    return _summary(tasks, truth, done, wall, grouping) | {"plant": plant}


def _summary(tasks: Sequence[Task], truth: list[Any], done: dict[str, float], wall: float,
             grouping: str) -> dict[str, Any]:
    if not truth:
        raise RuntimeError("no ground truth arrived: the simulator did not run")
    index = {f"/{r.team}/{r.robot}": i for i, r in enumerate(truth[0].robots)}
    sim = _sim_time(truth)
    rows = []
    for t in tasks:
        i = index[t.ns]
        xy = np.array([(m.robots[i].x, m.robots[i].y) for m in truth])
        th = np.array([m.robots[i].theta for m in truth])
        row: dict[str, Any] = {"robot": t.ns, "experiment": t.experiment, "chapter": t.chapter,
                               "reached_at_s": done.get(t.ns)}
        if t.experiment == "rotation" and t.heading is not None:
            # as bench/bench_control.py: from the first time the heading reaches the set angle
            err = np.angle(np.exp(1j * (th - t.heading)))
            crossed = np.nonzero(err >= 0.0)[0]
            after = np.abs(err[crossed[0]:]) if crossed.size else np.abs(err[-1:])
            row["max_heading_error_rad"] = float(after.max())
        else:
            row["max_deviation_m"] = _deviation(xy, t.path)
            end = np.array([t.goal.waypoints[-1].x, t.goal.waypoints[-1].y])
            row["final_error_m"] = float(np.hypot(*(xy[-1] - end)))
        rows.append(row)
    return {"grouping": grouping, "sim_seconds": sim, "wall_seconds": wall,
            "real_time_factor": sim / wall if wall > 0 else 0.0, "robots": rows}


TABLES = ("full", "conservative", "baseline")
# sim s: at the full stack's ~0.3x real time on 2 cores, `make match` ends within 4 minutes
DEFAULT_DURATION = 45.0
# wall s a lockstep tick waits for every robot's command: on a loaded machine (seen: load 20 on
# 2 cores) a robot's stack took over 2 s for a tick, the tick closed without its command and
# the game was no longer the same
LOCKSTEP_TIMEOUT = 10.0
# wall s between two looks at the match's processes: every round of the observer's loop (one per
# few messages) cost 11 waitpid calls, 0.03 CPU s per sim s
POLL_PERIOD = 0.2
# wall s of one round of the observer's loop: it takes everything that arrived meanwhile at once,
# where a round per message or two cost a wait-set fill and wait each (the observer is off the
# lockstep path: nothing waits for it); its queues below hold what arrives in that time
OBSERVER_PERIOD = 0.02
INTERRUPTED = 128 + 2  # the exit code of a match stopped by SIGINT / SIGTERM (its summary printed)
MODES = ("lockstep", "realtime")


def full_length() -> tuple[float, float]:
    """The referee's half length and half-time break, s (a full match: two halves, a break)."""
    from sim_bridge.referee import RefereeConfig

    config = RefereeConfig()
    return config.half_length, config.half_time_break


class Progress:
    """One line on ``stream``: sim time, score, real-time factor. On a terminal it updates in
    place (at most 5 times a second); otherwise a plain line every ``period`` wall seconds."""

    MIN_WALL = 1.0
    """Wall seconds of play before the line gives a real-time factor."""

    def __init__(self, total: float, stream: Any = None, period: float = 10.0) -> None:
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = total
        self.period = 0.2 if self.tty else period
        self._last = -math.inf
        self.shown = False

    def line(self, sim: float, wall: float, score: tuple[int, int]) -> str:
        # the first line comes at the first tick, a few ms of wall time in: no factor yet
        rate = f"{sim / wall:.2f}x real time" if wall >= self.MIN_WALL else "- real time"
        if math.isfinite(self.total):
            frac = min(sim / self.total, 1.0) if self.total > 0 else 1.0
            filled = round(20 * frac)
            head = f"[{'#' * filled}{'.' * (20 - filled)}] {sim:6.1f}/{self.total:.0f} s"
        else:
            head = f"sim {sim:6.1f} s"
        return f"{head} | cyan {score[0]} : {score[1]} magenta | wall {wall:5.0f} s | {rate}"

    def update(self, sim: float, wall: float, score: tuple[int, int], force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < self.period:
            return
        self._last = now
        text = self.line(sim, wall, score)
        if self.tty:
            self.stream.write(f"\r\033[K{text}")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()


class Observer:
    """What the match runner records from the graph, as the plain records of match_stats."""

    def __init__(self, node: Any, names: Sequence[str], foxglove: Any = None,
                 on_state: Callable[[float], object] | None = None) -> None:
        from omni_msgs.msg import (
            GroundTruth,
            KickerState,
            RefereeCommand,
            RefereeState,
            Role,
            RoleStatus,
        )
        from rclpy.qos import QoSProfile

        from omni_bringup.match_stats import Command, Kick, RoleChange
        from omni_runtime import qos
        from omni_runtime.fast_init import speed_up
        from omni_runtime.node import stamp_to_sec

        for kind in (GroundTruth, KickerState, RefereeCommand, RefereeState, RoleStatus):
            speed_up(kind)  # a plain node's takes: 100 ground truths per sim second
        self._stamp = stamp_to_sec
        self._Command, self._Kick, self._RoleChange = Command, Kick, RoleChange
        self.keys = [ns.strip("/") for ns in names]
        #: ground truth rows (t, ball x, y, vx, vy, then x, y, theta per robot), flat: a
        #: full-length match is 126 000 of them
        self.rows = array("d")
        self._truth_time = 0.0
        self._truth_order: dict[tuple[tuple[str, str], ...], tuple[int, ...]] = {}
        self.states: list[Any] = []
        self.commands: list[Any] = []
        self.kicks: list[Any] = []
        self.roles: list[Any] = []
        self.sides: list[tuple[float, bool]] = []
        self._kick_count: dict[str, int] = {}
        self._role: dict[str, str] = {}
        self._foxglove = foxglove
        self._on_state_hook = on_state
        self._command_names = {v: k for k, v in vars(RefereeCommand).items()
                               if k.isupper() and not k.startswith("TEAM_")
                               and isinstance(v, int)}
        self._teams = {RefereeCommand.TEAM_CYAN: "cyan", RefereeCommand.TEAM_MAGENTA: "magenta"}
        self._role_names = {v: k for k, v in vars(Role).items()
                            if k.isupper() and isinstance(v, int)}
        def queued(profile: QoSProfile) -> QoSProfile:
            """``profile`` with a queue for what arrives in a round of OBSERVER_PERIOD (a
            burst of referee commands republishes the state with each; 30 Hz kicker states
            need 2 at 1x real time, and a small match runs at several x)."""
            return QoSProfile(history=profile.history, depth=50,
                              reliability=profile.reliability, durability=profile.durability)

        node.create_subscription(GroundTruth, "/sim/ground_truth", self._on_truth, qos.STREAM)
        node.create_subscription(RefereeState, "/referee/state", self._on_state,
                                 queued(qos.LATCHED))
        node.create_subscription(RefereeCommand, "/referee/command", self._on_command,
                                 qos.STREAM)
        state = queued(qos.STATE)
        for ns, key in zip(names, self.keys, strict=True):
            team = key.split("/")[0]
            node.create_subscription(KickerState, f"{ns}/kicker_state",
                                     lambda m, k=key: self._on_kicker(k, m), state)
            node.create_subscription(RoleStatus, f"{ns}/role_status",
                                     lambda m, t=team: self._on_role(t, m), state)

    def sim_time(self) -> float:
        """The latest sim time seen: the ground truth's (every tick), or the referee state's
        (once a sim second, and at each command)."""
        state = self._stamp(self.states[-1].header.stamp) if self.states else 0.0
        return max(self._truth_time, state)

    def score(self) -> tuple[int, int]:
        st = self.states[-1] if self.states else None
        return (st.score_cyan, st.score_magenta) if st else (0, 0)

    def _on_truth(self, msg: Any) -> None:
        robots = msg.robots
        names = tuple((r.team, r.robot) for r in robots)
        order = self._truth_order.get(names)
        if order is None:  # a new line-up of the robots: where is each of ours
            by_key = {f"{team}/{robot}": i for i, (team, robot) in enumerate(names)}
            order = self._truth_order[names] = tuple(by_key.get(k, -1) for k in self.keys)
        if -1 in order:
            return  # not this match's robots
        t = self._stamp(msg.header.stamp)
        self._truth_time = max(self._truth_time, t)
        p, v = msg.ball_position, msg.ball_velocity
        row = [t, p.x, p.y, v.x, v.y]
        for i in order:
            r = robots[i]
            row += (r.x, r.y, r.theta)
        self.rows.extend(row)
        if self._foxglove is not None:
            self._foxglove.truth(msg)

    def _on_state(self, msg: Any) -> None:
        self.states.append(msg)
        t = self._stamp(msg.header.stamp)
        if not self.sides or self.sides[-1][1] != msg.cyan_defends_negative_x:
            self.sides.append((t, bool(msg.cyan_defends_negative_x)))
        if self._foxglove is not None:
            self._foxglove.referee(msg)
        if self._on_state_hook is not None:
            self._on_state_hook(t)

    def _on_command(self, msg: Any) -> None:
        self.commands.append(self._Command(
            self._stamp(msg.header.stamp), self._command_names.get(msg.command, str(msg.command)),
            self._teams.get(msg.team, "")))

    def _on_kicker(self, key: str, msg: Any) -> None:
        before = self._kick_count.get(key, 0)  # the count starts at 0 with the simulator
        if msg.kicks > before:
            t = self._stamp(msg.header.stamp)
            self.kicks += [self._Kick(t, key)] * (msg.kicks - before)
        self._kick_count[key] = max(before, msg.kicks)

    def _on_role(self, team: str, msg: Any) -> None:
        key = f"{team}/{msg.robot}"
        role = self._role_names.get(msg.role.id, str(msg.role.id))
        if self._role.get(key) != role:
            self._role[key] = role
            self.roles.append(self._RoleChange(self._stamp(msg.header.stamp), key, role))

    def track(self) -> Any:
        from omni_bringup.match_stats import Track

        rows = np.frombuffer(self.rows, dtype=float).reshape(-1, 5 + 3 * len(self.keys))
        return Track.from_rows(self.keys, rows[np.argsort(rows[:, 0], kind="stable")])


def image_topics(names: Sequence[str]) -> list[str]:
    """Regular expressions of the raw omni-camera topics, left out of a recording unless asked
    for (eight 240 x 240 rgb8 images at 30 Hz: about 40 MB per sim second)."""
    return [f"^{re.escape(ns)}/image$" for ns in names]


def play(grouping: str, seed: int, domain_id: int, duration: float, timeout: float,
         opponent: str, heads: int = 3, *, cyan: str = "full", mode: str = "lockstep",
         full: bool = False, record: str | None = None, topics: Sequence[str] = (),
         record_images: bool = False, report: str | None = None, foxglove: int | None = None,
         progress: bool = True,
         on_state: Callable[[float], object] | None = None) -> dict[str, Any]:
    """A refereed 4v4 match: both teams' whole stacks, cyan on the ``cyan`` role table, magenta
    on ``opponent``'s, for ``duration`` s of sim time (``full``: until the referee ends the
    second half of a full-length match), in ``mode`` (lockstep or realtime).

    Returns the summary: score, the referee's command log, every robot's complete rotations per
    minute (chapter 6, Fig. 14b), the statistics of :func:`omni_bringup.match_stats.summarize`,
    wall seconds (``startup_seconds`` of them before the first tick), the real-time factor (sim
    time over the wall time from the first tick), the CPU seconds of every process of the match
    (startup included), ``timed_out`` when ``timeout`` wall seconds ended it early and
    ``interrupted`` when a KeyboardInterrupt (Ctrl-C) did.

    ``record``: MCAP file of ``topics`` (all when empty; the raw images only with
    ``record_images``); ``report``: PNG file; ``foxglove``: port of a live Foxglove server.
    ``heads``: kicker heads the robots use (3, or 1 for the comparison of bench_team).
    ``on_state``: called with the sim time of each referee state as it arrives (once a sim
    second and at each command), in the runner's loop (bench_match snapshots CPU counters)."""
    import resource

    from omni_msgs.msg import RefereeState

    from omni_bringup.launcher import Supervisor, batch_this_thread, group_nodes
    from omni_bringup.match_stats import rotations_per_minute, summarize
    from omni_bringup.stack import robot_stack, sim_spec, team_stack
    from sim_bridge.world import default_robots

    for label, table in (("cyan", cyan), ("magenta", opponent)):
        if table not in TABLES:
            raise ValueError(f"{label} table {table!r} is not one of {', '.join(TABLES)}")
    if mode not in MODES:
        raise ValueError(f"mode {mode!r} is not one of {', '.join(MODES)}")
    lineup = default_robots()
    names = [f"/{s.key}" for s in lineup]
    if full:
        half, pause = full_length()
        sim_params = {"half_length": half, "half_time_break": pause}
        duration = math.inf
    else:
        sim_params = {"half_length": max(duration, 1.0)}
    specs = [sim_spec(names, [s.pose for s in lineup], seed, markers_rate=0.0,
                      lockstep_timeout=LOCKSTEP_TIMEOUT, mode=mode, **sim_params)]
    for ns, spec in zip(names, lineup, strict=True):
        specs += robot_stack(ns, spec.pose, play=True, heads=heads)
    specs += team_stack("cyan", ["r1", "r2", "r3", "r4"], table=cyan)
    specs += team_stack("magenta", ["r1", "r2", "r3", "r4"], table=opponent)
    groups = group_nodes(specs, grouping)
    if record:  # its own process whatever the grouping, started first: tick 0 is recorded
        from omni_bringup.recorder import provenance, recorder_spec

        os.makedirs(os.path.dirname(os.path.abspath(record)), exist_ok=True)
        groups = {"recorder": [recorder_spec(
            record, topics=tuple(topics),
            exclude=() if record_images or topics else tuple(image_topics(names)),
            metadata=provenance(specs, seed, cyan=cyan, magenta=opponent, grouping=grouping,
                                mode=mode, heads=heads,
                                duration="full" if full else duration))], **groups}
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(env)
    # lockstep: the pace is the CPU's, so SCHED_BATCH for every process of the match, this
    # one too (launcher.Supervisor, launcher.batch_this_thread: measured there)
    lockstep = mode == "lockstep"
    unbatch = batch_this_thread() if lockstep else lambda: None
    try:
        context, node, executor = observer_node(domain_id)  # first: it refuses a busy domain
    except BaseException:
        unbatch()
        raise
    bridge = None
    if foxglove is not None:
        from omni_bringup.foxglove import FoxgloveBridge

        try:
            bridge = FoxgloveBridge(foxglove)
        except BaseException:
            node.destroy_node()
            context.try_shutdown()
            unbatch()
            raise
    executor.max_take = 1_000_000  # a round takes everything that arrived (OBSERVER_PERIOD)
    seen = Observer(node, names, bridge, on_state)
    supervisor = Supervisor(groups, env=env, restart=False, log=lambda m: None, batch=lockstep)
    bar = Progress(duration) if progress else None
    def cpu_now() -> float:
        return sum(u.ru_utime + u.ru_stime for u in (
            resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)))

    cpu0 = cpu_now()
    wall0 = time.monotonic()
    supervisor.start()

    def ended() -> bool:
        return bool(seen.states) and seen.states[-1].stage == RefereeState.STAGE_ENDED

    first_tick: float | None = None  # wall time of the first ground truth: the match is on

    def playing() -> float:
        return time.monotonic() - first_tick if first_tick is not None else 0.0

    interrupted = False  # Ctrl-C (or SIGTERM, see main): the summary of what was played
    # While the match is on, SIGINT and SIGTERM only raise a flag the loop reads: an exception
    # raised from a signal handler inside a message conversion (rclpy calls the message classes
    # from C) came out as pybind11's "Unable to convert call argument" instead.
    stop = threading.Event()
    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {sig: signal.signal(sig, lambda _s, _f: stop.set())
                    for sig in (signal.SIGINT, signal.SIGTERM)}
    polled = -math.inf
    try:
        try:
            while (seen.sim_time() < duration and not ended() and supervisor.failed is None
                   and time.monotonic() - wall0 < timeout and not stop.is_set()):
                start = time.monotonic()
                executor.spin_once(timeout_sec=0.05)
                rest = OBSERVER_PERIOD - (time.monotonic() - start)
                if rest > 0.0:
                    time.sleep(rest)
                if time.monotonic() - polled >= POLL_PERIOD:
                    polled = time.monotonic()
                    supervisor.poll()
                if first_tick is None and seen.rows:
                    first_tick = time.monotonic()
                if bar is not None and seen.states:
                    bar.update(seen.sim_time(), playing(), seen.score())
        except KeyboardInterrupt:
            interrupted = True
        interrupted = interrupted or stop.is_set()
        if bar is not None and seen.states:
            bar.update(seen.sim_time(), playing(), seen.score(), force=True)
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        if bar is not None:
            bar.close()
        supervisor.stop()
        node.destroy_node()
        context.try_shutdown()
        if bridge is not None:
            bridge.close()
        unbatch()
    wall, played = time.monotonic() - wall0, playing()
    cpu = cpu_now() - cpu0  # every process of the match, the runner included
    timed_out = not interrupted and not ended() and seen.sim_time() < duration
    if supervisor.failed and not interrupted:  # on a terminal, Ctrl-C stops the nodes too
        raise RuntimeError(supervisor.failed)
    if not seen.states or not seen.rows:
        raise RuntimeError("no referee state or ground truth arrived: the simulator did not run")
    sim = seen.sim_time()
    track = seen.track()
    stats = summarize(track, commands=seen.commands, kicks=seen.kicks, roles=seen.roles,
                      sides=seen.sides)
    cyan_goals, magenta_goals = seen.score()
    score = {"cyan": cyan_goals, "magenta": magenta_goals}
    summary: dict[str, Any] = {
        "sim_seconds": sim, "wall_seconds": wall, "startup_seconds": wall - played,
        "real_time_factor": sim / played if played > 0 else 0.0, "timed_out": timed_out,
        "interrupted": interrupted,
        "cpu_seconds": cpu, "cpu_seconds_per_sim_second": cpu / sim if sim > 0 else None,
        "score": score, "seed": seed, "cyan": cyan, "opponent": opponent,
        "grouping": grouping, "mode": mode, "heads": heads,
        "rotations_per_minute": rotations_per_minute(track),
        "referee": [(round(c.t, 2), c.name, c.team) for c in seen.commands],
        **stats.to_dict()}
    if report:
        from omni_bringup.report import write_report

        write_report(report, track, stats, score, f"seed {seed}: cyan ({cyan}) {cyan_goals} : "
                     f"{magenta_goals} magenta ({opponent}), {mode}, {grouping}")
        summary["report"] = report
    if record:
        summary["record"] = record
    return summary


def _print_summary(game: dict[str, Any], out: Any) -> None:
    score = game["score"]
    print(f"\nfinal score: cyan ({game['cyan']}) {score['cyan']} : {score['magenta']} magenta "
          f"({game['opponent']}) - {game['sim_seconds']:.1f} s of sim time in "
          f"{game['wall_seconds']:.0f} s wall ({game['real_time_factor']:.2f}x real time, "
          f"{game['cpu_seconds_per_sim_second']:.1f} CPU s per sim s), {game['mode']}, "
          f"{game['grouping']}, seed {game['seed']}", file=out)
    for g in game["goals"]:
        print(f"  goal {g['team']} at {g['t']:.1f} s", file=out)
    print(f"{'':12s} {'cyan':>8s} {'magenta':>8s}", file=out)
    print(f"{'possession':12s} " + " ".join(f"{game['possession'][t] * 100:7.0f}%"
                                            for t in ("cyan", "magenta")), file=out)
    for key in ("kicks", "shots", "passes"):
        print(f"{key:12s} " + " ".join(f"{game[key][t]:8d}" for t in ("cyan", "magenta")),
              file=out)
    print(f"({game['in_play_seconds']:.0f} s in play, {game['touches']} touches)", file=out)
    print(f"{'robot':12s} {'distance':>9s} {'rot/min':>8s}  time per role", file=out)
    for robot, dist in game["distance_m"].items():
        roles = ", ".join(f"{r} {s:.0f} s" for r, s in game["role_seconds"].get(robot,
                                                                               {}).items())
        print(f"{robot:12s} {dist:7.1f} m {game['rotations_per_minute'][robot]:8.1f}  "
              f"{roles or '-'}", file=out)
    for key, what in (("record", "recording"), ("report", "report")):
        if key in game:
            print(f"{what}: {game[key]}", file=out)


def _domains(spec: str, jobs: int) -> list[int]:
    """``--domain-id``: one id (jobs use it and the next ones) or one per job, comma-separated."""
    try:
        ids = [int(v) for v in spec.split(",")]
    except ValueError:
        raise ValueError(f"--domain-id {spec!r}: an integer or a comma-separated list") from None
    if len(ids) == 1:
        ids = [ids[0] + k for k in range(jobs)]
    if len(ids) < jobs or len(set(ids)) != len(ids):
        raise ValueError(f"--domain-id {spec!r}: need {jobs} distinct ids for --jobs {jobs}")
    if not all(0 <= d <= 101 for d in ids):
        raise ValueError(f"--domain-id {spec!r}: ids must be in 0..101")
    return ids[:jobs]


def _outcome(code: int, out: str, log: Any) -> tuple[dict[str, Any] | None, str]:
    """A finished match process: its summary, or why there is none."""
    if code == 0:
        return json.loads(out), ""
    if code in (1, INTERRUPTED) and out.strip():  # a summary: the timeout or a signal stopped it
        how = "timed out" if code == 1 else "interrupted"
        return None, f"{how} at {json.loads(out)['sim_seconds']:.1f} s of sim time"
    log.seek(0)
    return None, f"exit code {code}: " + " | ".join(log.read().strip().splitlines()[-5:])


def _print_aggregate(result: dict[str, Any], out: Any) -> None:
    """The plain-text form of the result of ``--matches``."""
    lo, hi = result["cyan_win_rate_ci95"]
    dlo, dhi = result["mean_goal_difference_ci95"]
    print(f"{result['matches']} matches, cyan ({result['cyan']}) vs magenta "
          f"({result['opponent']}): {result['cyan_wins']} won, {result['draws']} drawn, "
          f"{result['cyan_losses']} lost\ncyan win rate {result['cyan_win_rate']:.2f} (Wilson "
          f"95 %: {lo:.2f} .. {hi:.2f}); mean goal difference "
          f"{result['mean_goal_difference']:+.2f} (t 95 %: "
          + (f"{dlo:+.2f} .. {dhi:+.2f})" if dlo is not None else "needs 2 matches)"), file=out)
    for game in result["games"]:
        print(f"  seed {game['seed']}: cyan {game['cyan']} : {game['magenta']} magenta",
              file=out)
    if result["failed"]:
        print(f"{len(result['failed'])} failed: " + "; ".join(result["failed"]), file=out)


def _play_many(args: argparse.Namespace, child_args: list[str], domains: list[int]) -> int:
    """``--matches N --jobs J``: each match its own omni-match process (``--json``) on a domain
    of its own; then cyan's wins, draws and losses with the intervals of match_stats."""
    import subprocess
    import tempfile

    from omni_bringup.match_stats import aggregate

    seeds = list(range(args.seed, args.seed + args.matches))
    free = list(domains)
    running: dict[int, tuple[subprocess.Popen[str], int, Any, Any]] = {}
    games: dict[int, dict[str, Any]] = {}
    failures: list[str] = []
    wall0 = time.monotonic()
    pending = list(seeds)
    interrupted = False
    while pending or running:
        try:
            while pending and free:
                seed, domain = pending.pop(0), free.pop(0)
                # files, not pipes, so that a long summary never blocks the child (closed below)
                out = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115
                log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115
                cmd = [sys.executable, "-m", "omni_bringup.match", *child_args, "--json",
                       "--seed", str(seed), "--domain-id", str(domain)]
                cmd += ["--no-record"] if args.no_record else [
                    "--record", os.path.join(args.out, f"match-{seed}.mcap")]
                cmd += ["--report", os.path.join(args.out, f"match-{seed}.png")]
                # a session of its own: a Ctrl-C reaches it once, from here (below)
                running[seed] = (subprocess.Popen(cmd, stdout=out, stderr=log, text=True,
                                                  start_new_session=True), domain, out, log)
            time.sleep(0.2)
            for seed, (proc, domain, out, log) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[seed]
                free.append(domain)
                out.seek(0)
                game, failure = _outcome(proc.returncode, out.read(), log)
                if game is not None:
                    games[seed] = game
                    print(f"  seed {seed}: cyan {game['score']['cyan']} : "
                          f"{game['score']['magenta']} magenta ({len(games)}/{len(seeds)} done, "
                          f"{time.monotonic() - wall0:.0f} s)", file=sys.stderr, flush=True)
                else:
                    failures.append(f"seed {seed}: {failure}")
                    print(f"  {failures[-1]}", file=sys.stderr, flush=True)
                out.close()
                log.close()
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: each match under way sums up and ends
            pending.clear()
            if not interrupted:
                print("interrupted: stopping the matches under way", file=sys.stderr, flush=True)
                for proc, *_ in running.values():
                    proc.send_signal(signal.SIGINT)
            interrupted = True
    if not games:
        print("interrupted before any match ended" if interrupted else "every match failed",
              file=sys.stderr)
        return INTERRUPTED if interrupted else 1
    result = aggregate([games[s]["score"] for s in seeds if s in games])
    result |= {"games": [{"seed": s, **games[s]["score"]} for s in seeds if s in games],
               "failed": failures, "cyan": args.cyan, "opponent": args.magenta,
               "wall_seconds": time.monotonic() - wall0,
               "real_time_factor": sum(games[s]["sim_seconds"] for s in games)
               / max(sum(games[s]["wall_seconds"] for s in games), 1e-9)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        _print_aggregate(result, sys.stdout)
    return INTERRUPTED if interrupted else 0 if not failures else 1


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Names a default only where the help does not, and only one worth naming."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default in (None, False, "", argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


def _interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="omni-match", description=(__doc__ or "").split(
        "\n")[0].replace("``", ""), formatter_class=_Help)
    parser.add_argument("--section8", action="store_true",
                        help="instead of the game: the chapter's section 8 experiments")
    parser.add_argument("--seed", type=int, default=1, help="the simulator's seed")
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION,
                        help="match length, sim s")
    parser.add_argument("--full-length", action="store_true",
                        help="two halves of the referee's half length and the break")
    parser.add_argument("--cyan", default="full", choices=TABLES, help="cyan's role table")
    parser.add_argument("--magenta", "--opponent", dest="magenta", default="full",
                        choices=TABLES, help="magenta's role table")
    parser.add_argument("--grouping", default="per-robot",
                        choices=GROUPINGS,
                        help="processes: one per robot, one per team, one per node, or one "
                             "for all (single: a lockstep match that repeats message for "
                             "message)")
    parser.add_argument("--mode", default="lockstep", choices=MODES,
                        help=f"lockstep (each tick waits, up to {LOCKSTEP_TIMEOUT:g} wall s, "
                        "for every robot's command) or realtime (paced by the wall clock)")
    parser.add_argument("--out", default="out",
                        help="folder of the record and report when not named (default: out)")
    parser.add_argument("--record", metavar="FILE.mcap",
                        help="MCAP file (default: OUT/match-SEED.mcap)")
    parser.add_argument("--no-record", action="store_true", help="record nothing")
    parser.add_argument("--topics", default="",
                        help="comma-separated topics to record (default: all but the images)")
    parser.add_argument("--record-images", action="store_true",
                        help="record the raw camera images too (~40 MB per sim s)")
    parser.add_argument("--report", metavar="FILE.png",
                        help="PNG report (default: OUT/match-SEED.png)")
    parser.add_argument("--json", action="store_true",
                        help="the summary as JSON on stdout, nothing else there")
    parser.add_argument("--foxglove", type=int, metavar="PORT",
                        help="serve the match live to Foxglove on this port")
    parser.add_argument("--matches", type=int, default=1, help="matches, seeds SEED..")
    parser.add_argument("--jobs", type=int, default=1, help="matches played at once")
    parser.add_argument("--domain-id", default=os.environ.get("ROS_DOMAIN_ID") or "0",
                        help="ROS domain id, default $ROS_DOMAIN_ID or 0 (with --jobs: the "
                        "first of consecutive ids, or one per job: 80,81)")
    parser.add_argument("--timeout", type=float, default=None,
                        help="wall seconds at most per match, a guard against a hang "
                        "(default: 30 x its length + 300)")
    parser.add_argument("--plant", default="sim", choices=("sim", "model"),
                        help="--section8: sim (pybullet + vision + localization) or model "
                        "(eq. 15 + noise)")
    parser.add_argument("--sim-seconds", type=float, default=30.0,
                        help="--section8: sim seconds at most")
    args = parser.parse_args(argv)
    try:
        domains = _domains(args.domain_id, max(1, args.jobs))
    except ValueError as err:
        parser.error(str(err))
    if args.matches < 1 or args.jobs < 1:
        parser.error("--matches and --jobs must be at least 1")
    if not args.duration > 0 or not math.isfinite(args.duration):
        parser.error("--duration must be a positive number of sim seconds")
    if args.timeout is not None and not (args.timeout > 0 and math.isfinite(args.timeout)):
        parser.error("--timeout must be a positive number of wall seconds")
    topics = [t.strip() for t in args.topics.split(",") if t.strip()]
    if not all(t.startswith("/") for t in topics):
        parser.error(f"--topics {args.topics!r}: absolute topic names, e.g. "
                     "/sim/ground_truth,/referee/state")
    if args.foxglove is not None and not 0 < args.foxglove < 65536:
        parser.error("--foxglove must be a port in 1..65535")
    if args.matches > 1 and (args.record or args.report or args.foxglove is not None):
        parser.error("--record, --report and --foxglove name one match's files or port; "
                     "with --matches every match writes OUT/match-SEED.mcap and .png")
    signal.signal(signal.SIGTERM, _interrupt)  # a SIGTERM ends the match as Ctrl-C does
    # and SIGINT always does: a runner started with SIGINT ignored (a shell's background job)
    # kept ignoring it while its nodes, which set their own handlers, stopped on it (exit 1,
    # "sim died (exit code 0)", instead of the summary and 130)
    signal.signal(signal.SIGINT, _interrupt)
    if args.section8:
        return _section8(args, domains[0])
    if args.matches > 1:
        child = ["--duration", str(args.duration), "--cyan", args.cyan, "--magenta",
                 args.magenta, "--grouping", args.grouping, "--mode", args.mode]
        child += ["--full-length"] * args.full_length + ["--record-images"] * args.record_images
        child += ["--topics", args.topics] if args.topics else []
        child += ["--timeout", str(args.timeout)] if args.timeout is not None else []
        return _play_many(args, child, domains)
    return _play_one(args, domains[0])


def _play_one(args: argparse.Namespace, domain_id: int) -> int:
    half, pause = full_length()
    length = 2.0 * half + pause if args.full_length else args.duration
    timeout = args.timeout if args.timeout is not None else 30.0 * length + 300.0
    record = None if args.no_record else (
        args.record or os.path.join(args.out, f"match-{args.seed}.mcap"))
    report = args.report or os.path.join(args.out, f"match-{args.seed}.png")
    info = sys.stderr if args.json else sys.stdout
    what = "full-length" if args.full_length else f"{args.duration:g} s"
    print(f"omni-match: a {what} 4v4 match, cyan ({args.cyan}) vs magenta ({args.magenta}), "
          f"both teams' whole stacks, {args.mode}, {args.grouping}, seed {args.seed}, domain "
          f"{domain_id}", file=info, flush=True)
    stdout = None
    if args.json:  # the nodes' processes inherit fd 1: point it at stderr while they run
        sys.stdout.flush()
        stdout = os.dup(1)
        os.dup2(2, 1)
    try:
        game = play(args.grouping, args.seed, domain_id, args.duration, timeout, args.magenta,
                    cyan=args.cyan, mode=args.mode, full=args.full_length, record=record,
                    topics=[t.strip() for t in args.topics.split(",") if t.strip()],
                    record_images=args.record_images, report=report, foxglove=args.foxglove)
    except (RuntimeError, ValueError, OSError, ImportError) as err:
        print(f"match failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # before the match was on: nothing to sum up
        print("interrupted", file=sys.stderr)
        return INTERRUPTED
    finally:
        if stdout is not None:
            os.dup2(stdout, 1)
            os.close(stdout)
    if game["timed_out"]:
        print(f"warning: stopped by the wall-clock timeout ({timeout:.0f} s) at "
              f"{game['sim_seconds']:.1f} s of sim time", file=sys.stderr)
    if game["interrupted"]:
        print(f"interrupted at {game['sim_seconds']:.1f} s of sim time", file=sys.stderr)
    if args.json:
        print(json.dumps(game, indent=2))
    else:
        _print_summary(game, sys.stdout)
    return INTERRUPTED if game["interrupted"] else 1 if game["timed_out"] else 0


def _section8(args: argparse.Namespace, domain_id: int) -> int:
    timeout = args.timeout if args.timeout is not None else 300.0
    stack = ("the pybullet simulator with 8 omni-cameras; per robot vision, odometry, "
             "localization\nand control" if args.plant == "sim" else
             "the eq. 15 model bridge with the chapter's feedback noise; per robot odometry\n"
             "and control")
    print(f"The chapter's section 8 experiments: {stack}, each robot its own process,\nin "
          "lockstep.", flush=True)
    try:
        summary = run(args.plant, args.grouping, args.seed, domain_id, timeout,
                      args.sim_seconds)
    except RuntimeError as err:
        print(f"match failed: {err}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"\n{summary['sim_seconds']:.1f} s of sim time in {summary['wall_seconds']:.1f} s "
          f"wall ({summary['real_time_factor']:.2f}x real time, plant {summary['plant']}, "
          f"grouping {summary['grouping']})")
    print(f"{'robot':12s} {'experiment':11s} {'max deviation':>14s} {'final error':>12s}  "
          f"{'chapter':s}")
    for r in summary["robots"]:
        dev = (f"{r['max_heading_error_rad']:.3f} rad" if "max_heading_error_rad" in r
               else f"{r['max_deviation_m'] * 100:.1f} cm")
        fin = f"{r['final_error_m'] * 100:.1f} cm" if "final_error_m" in r else "-"
        flag = "" if r["reached_at_s"] is not None else "  (not reached)"
        print(f"{r['robot']:12s} {r['experiment']:11s} {dev:>14s} {fin:>12s}  {r['chapter']}"
              f"{flag}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
