"""A team at a venue: hosts as Linux network namespaces on one bridge (issue 9, item 3).

The venue is a namespace holding a bridge ``br0``; every host is a namespace joined to it by a
veth pair (``p-<host>`` on the bridge side, ``eth0`` in the host) with an address
``10.77.0.<n>/24``. Cutting a host's radio sets its bridge port down; the host's own localhost
stays up. Each host runs its nodes as ``python -m omni_runtime --plan`` processes inside its
namespace: the ground station (world model, AI Core) and each robot (a model bridge standing in
for the motors, odometry, control, Role Engine) in the local domain, and beside them, alone in
its process, the host's team link. All of them run with the loopback-only Fast DDS profile
(:func:`team_link.core.localhost_profile`); only the radio half of each team link, a child of
its process, joins the radio domain on the venue network. Fast DDS is limited to UDP
(``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``) because the namespaces share ``/dev/shm``, which separate
machines do not.

:class:`VenueProbe` records what a host's localhost carries as JSON lines (on a robot it also
turns the model bridge's pose into the robot's local world, stamped by the wall clock as on a
real robot, with a ball circling the centre: the model bridge has none, and a ball to chase
keeps the robots moving); ``tests/system/test_netns.py`` and ``bench/bench_team_link.py`` read
them.

Needs root and iproute2 (``ip netns``, veth, bridge). The kernel of these machines has no netem
qdisc (``tc qdisc ... netem`` fails with "Specified qdisc kind is unknown"), so loss and delay
are the team links' own ``impair.*`` parameters.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from omni_msgs.msg import (
    LocalWorld,
    MotionGoal,
    MotorVoltages,
    RoleAssignment,
    RoleStatus,
    TeamWorldModel,
    WorldObject,
)

from omni_bringup.stack import robot_stack, team_link_spec, team_stack
from omni_runtime import qos
from omni_runtime.names import FIELD_FRAME
from omni_runtime.node import OmniNode, sec_to_stamp, stamp_to_sec
from omni_runtime.params import Param
from omni_runtime.process import NodeSpec
from team_link.core import localhost_profile

__all__ = ["Venue", "VenueProbe", "venue_problem"]

ROOT = Path(__file__).resolve().parents[1]
RADIO_IP = "10.77.0.{}"


class VenueProbe(OmniNode):
    """Records a host's localhost as JSON lines (``out``); on a robot (``robot`` set) it also
    publishes the robot's local world from the model bridge's pose at 10 Hz, seeing the ball
    of :func:`scripted_ball`."""

    PARAMS = (Param("out", "", "JSON-lines file", read_only=True),
              Param("robot", "", "robot name, or empty on the ground station", read_only=True))

    def __init__(self, name: str, **kw: Any) -> None:
        super().__init__(name, **kw)
        self._out = open(self.params["out"], "a", buffering=1)  # noqa: SIM115 (node lifetime)
        self._pose: Any = None
        ns = self.get_namespace()
        team = ns.strip("/").split("/")[0]
        self.create_subscription(TeamWorldModel, f"/{team}/team_world_model", self._on_model,
                                 qos.STATE)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, qos.STATE)
        if not self.params["robot"]:
            return
        self._world = self.create_publisher(LocalWorld, f"{ns}/local_world", qos.STATE)
        self.create_subscription(PoseWithCovarianceStamped, f"{ns}/pose", self._on_pose,
                                 qos.SENSOR)
        self.create_subscription(MotorVoltages, f"{ns}/motor_voltages", self._on_volts,
                                 qos.COMMAND)
        self.create_subscription(MotionGoal, f"{ns}/motion_goal", self._on_goal, qos.LATCHED)
        self.create_subscription(RoleStatus, f"{ns}/role_status", self._on_status, qos.STATE)
        self.create_subscription(RoleAssignment, f"/{team}/role_assignment", self._on_roles,
                                 qos.LATCHED)
        self.create_timer(0.1, self._report)

    def _log(self, kind: str, **values: Any) -> None:
        self._out.write(json.dumps({"t": time.time(), "kind": kind, **values}) + "\n")

    def _on_volts(self, msg: MotorVoltages) -> None:
        self._log("volts", v=list(msg.voltages))

    def _on_goal(self, msg: MotionGoal) -> None:
        self._log("goal", id=msg.goal_id)

    def _on_status(self, msg: RoleStatus) -> None:
        self._log("status", role=msg.role.id)

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        self._pose = msg.pose
        self._log("pose", x=msg.pose.pose.position.x, y=msg.pose.pose.position.y)

    def _report(self) -> None:
        if self._pose is None:
            return
        team = self.get_namespace().strip("/").split("/")[0]
        out = LocalWorld(team=team, robot=self.params["robot"], pose=self._pose,
                         pose_confidence=0.9)
        out.pose.covariance = [0.01 if i in (0, 7, 35) else 0.0 for i in range(36)]
        out.header.stamp = sec_to_stamp(time.time())
        out.header.frame_id = FIELD_FRAME
        t = time.time()
        x, y, vx, vy = scripted_ball(t)
        out.ball_visible = True
        out.ball = WorldObject(kind=WorldObject.BALL, covariance=[0.01, 0.0, 0.0, 0.01],
                               confidence=0.9, last_seen=out.header.stamp)
        out.ball.position.x, out.ball.position.y = x, y
        out.ball.velocity.x, out.ball.velocity.y = vx, vy
        self._world.publish(out)

    def _on_model(self, msg: TeamWorldModel) -> None:
        self._log("model", stamp=stamp_to_sec(msg.header.stamp),
                  active=sorted(r.name for r in msg.robots if r.active),
                  xs=[r.x for r in msg.robots])

    def _on_roles(self, msg: RoleAssignment) -> None:
        self._log("roles", seq=msg.sequence, roles={e.robot: e.role.id for e in msg.assignments})

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            if s.name.endswith("/team_link"):
                self._log("link", name=s.name, values={kv.key: kv.value for kv in s.values})

    def destroy_node(self) -> None:
        self._out.close()
        super().destroy_node()


def scripted_ball(t: float, radius: float = 2.5, omega: float = 0.3) -> tuple[float, ...]:
    """Where the robots see the ball at wall time ``t``: (x, y, vx, vy) on an ellipse around
    the centre (``radius`` by 0.6 ``radius``, m; ``omega`` rad/s)."""
    c, s = math.cos(omega * t), math.sin(omega * t)
    return (radius * c, 0.6 * radius * s, -radius * omega * s, 0.6 * radius * omega * c)


def venue_problem() -> str | None:
    """Why network namespaces cannot be made here, or None."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        return "the venue needs root and iproute2's ip (network namespaces, veth, bridge)"
    probe = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    return f"ip netns is unavailable: {probe.stderr.strip()}" if probe.returncode else None


def _ip(*args: str) -> None:
    proc = subprocess.run(["ip", *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)} failed: {proc.stderr.strip()}")


class Venue:
    """Namespaces joined to one bridge, the processes in them, their records (in ``out``).

    ``tag`` prefixes every namespace name, so that parallel venues never collide; use it as a
    context manager (or call :meth:`close`) so namespaces and processes go even on failure.
    """

    def __init__(self, out: Path, tag: str, env: Mapping[str, str]) -> None:
        self.tag = tag
        self.out = out
        self.env = {**env, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT",
                    "FASTRTPS_DEFAULT_PROFILES_FILE": str(localhost_profile()),
                    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "PYTHONUNBUFFERED": "1"}
        self.hosts: list[str] = []
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._venue = f"{tag}-venue"
        self._made: list[str] = []
        try:
            self._add_ns(self._venue)
            _ip("-n", self._venue, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip("-n", self._venue, "link", "set", "br0", "up")
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> Venue:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def _add_ns(self, name: str) -> None:
        _ip("netns", "add", name)
        self._made.append(name)

    def ns(self, host: str) -> str:
        return f"{self.tag}-{host}"

    def add_host(self, host: str) -> None:
        """A namespace ``host`` with ``eth0`` on the venue's bridge."""
        ns = self.ns(host)
        self._add_ns(ns)
        self.hosts.append(host)
        port = f"p-{host}"
        _ip("-n", self._venue, "link", "add", port, "type", "veth", "peer", "name", "eth0",
            "netns", ns)
        _ip("-n", self._venue, "link", "set", port, "master", "br0", "up")
        _ip("-n", ns, "link", "set", "lo", "up")
        _ip("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
        _ip("-n", ns, "link", "set", "eth0", "up")
        _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")

    def address(self, host: str) -> str:
        """The IPv4 address of ``host`` on the venue network."""
        return RADIO_IP.format(self.hosts.index(host) + 1)

    def link(self, host: str, up: bool) -> None:
        """Cut (``up`` False) or restore the radio of ``host``."""
        _ip("-n", self._venue, "link", "set", f"p-{host}", "up" if up else "down")

    def start(self, name: str, host: str, argv: Sequence[str],
              env: Mapping[str, str] | None = None) -> None:
        """Run ``python argv`` in ``host``'s namespace, its output in ``<out>/<name>.log``."""
        log = open(self.out / f"{name}.log", "wb")  # noqa: SIM115 (closed with the process)
        self.procs[name] = subprocess.Popen(
            ["ip", "netns", "exec", self.ns(host), sys.executable, *argv], cwd=ROOT,
            env=dict(env or self.env), stdout=log, stderr=subprocess.STDOUT)
        log.close()

    def start_nodes(self, name: str, host: str, specs: Sequence[NodeSpec]) -> None:
        """Run ``specs`` in one process (the launcher's process entry) on ``host``."""
        plan = self.out / f"{name}.yaml"
        plan.write_text(yaml.safe_dump({"nodes": [asdict(s) for s in specs]}))
        self.start(name, host, ["-m", "omni_runtime", "--plan", str(plan), "--group", name])

    def start_team(self, team: str, robots: Sequence[str], key_file: Path, radio_domain: int,
                   link: Mapping[str, Any] | None = None) -> None:
        """Hosts ``ground`` and one per robot, each with its stack, probe and team link
        (``link``: extra team-link parameters, e.g. ``impair.loss``)."""
        extra = dict(link or {})
        for host in ("ground", *robots):
            self.add_host(host)
        central = team_stack(team, robots)
        for spec in central:
            if spec.name == "ai_core":
                spec.parameters["play_without_referee"] = True
        self.start_nodes("central", "ground", [*central, self.probe(f"/{team}", "ground")])
        self.start_nodes("link-ground", "ground", [team_link_spec(
            team, None, str(key_file), radio_domain, robots=robots, **extra)])
        for k, robot in enumerate(robots):
            ns = f"/{team}/{robot}"
            start = (-2.0 + 2.0 * k, 1.0, 0.0)
            stack = [s for s in robot_stack(ns, start, vision=False, play=True)
                     if s.name != "kicker"]  # no kicker plant in the model bridge
            bridge = NodeSpec("sim_bridge.model_node:ModelBridgeNode", "model_bridge", "", {
                "robots": [ns], "poses": [float(v) for v in start], "mode": "realtime",
                "rate": 50.0, "start_settle": 0.5})
            self.start_nodes(f"stack-{robot}", robot, [bridge, *stack,
                                                       self.probe(ns, robot, robot)])
            self.start_nodes(f"link-{robot}", robot, [team_link_spec(
                team, robot, str(key_file), radio_domain, **extra)])

    def probe(self, ns: str, record: str, robot: str = "") -> NodeSpec:
        return NodeSpec("omni_bringup.venue:VenueProbe", "probe", ns,
                        {"out": str(self.out / f"{record}.jsonl"), "robot": robot})

    def dead(self, ignore: Sequence[str] = ()) -> str:
        """What exited so far (with the end of its log), or empty."""
        return "; ".join(f"{n} exited {p.returncode}: {self.log(n)}"
                         for n, p in self.procs.items()
                         if n not in ignore and p.poll() is not None)

    def log(self, name: str) -> str:
        return (self.out / f"{name}.log").read_text(errors="replace")[-3000:]

    def records(self, name: str, kind: str | None = None) -> list[dict[str, Any]]:
        """The complete JSON lines of record ``name`` [of ``kind``]."""
        path = self.out / f"{name}.jsonl"
        if not path.exists():
            return []
        rows = [json.loads(line) for line in path.read_text().splitlines()
                if line.endswith("}")]
        return rows if kind is None else [r for r in rows if r["kind"] == kind]

    def wait(self, cond: Callable[[], bool], timeout: float, what: str,
             status: Callable[[], str] = lambda: "") -> None:
        """Poll ``cond`` until it holds; fail naming ``what`` after ``timeout`` s or as soon
        as a process dies."""
        end = time.monotonic() + timeout
        while not cond():
            dead = self.dead()
            if dead or time.monotonic() > end:
                raise AssertionError(f"waiting for {what}: {dead or 'timed out'} {status()}")
            time.sleep(0.2)

    def stop(self, name: str) -> None:
        proc = self.procs.pop(name)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=8)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def close(self) -> None:
        """Stop every process (SIGINT, then SIGKILL) and delete every namespace made."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for name in list(self.procs):
            self.stop(name)
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made.clear()
