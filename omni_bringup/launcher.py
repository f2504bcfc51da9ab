"""``omni-launch``: run a plan of nodes grouped into processes, and keep them running.

A plan (YAML) lists nodes with their class, name, namespace, parameters and group::

    ros_args: [--params-file, omni_bringup/config/robot.yaml]   # optional, for every process
    nodes:
      - {cls: "omni_kinematics.node:OdometryNode", name: odometry, namespace: /cyan/r1,
         group: cyan/r1, parameters: {publish_tf: true}}

Or, without a plan, one real robot (DESIGN.md "Sim and real"): its motor-board driver on a serial
port, [its camera,] and the same robot stack as in the simulator, in one process::

    omni-launch --board /dev/ttyACM0 --namespace /cyan/r1 [--camera /dev/video0] \
                [--start X Y THETA] [--play] [--ros-args --params-file robot.yaml]

Groupings (DESIGN.md "Processes"): ``per-robot`` (default) puts each ``group`` in one process,
``per-team`` a team's nodes (its robots' and its central ones: messages between them then stay
in the process, :mod:`omni_runtime.intra`) and keeps the others as in ``per-robot``,
``per-node`` gives every node its own process, ``single`` runs everything in one. The supervisor
restarts a process that dies (back-off 0.2 s doubling to 2 s; not one that refused its
configuration), and on SIGINT/SIGTERM stops every process: SIGINT first, SIGKILL after a grace
time. It gives each process it starts a DDS participant id, in turn from
:func:`omni_runtime.dds_profile.supervised_ids`, so that a restarted process does not take its
dead predecessor's (and with it its shared-memory port: see that module); after a process
killed by a signal it removes the shared-memory segments left without an owner.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import functools
import itertools
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from omni_bringup.registry import resolve
from omni_runtime.dds_profile import PARTICIPANT_ID_VAR, remove_dead_segments, supervised_ids
from omni_runtime.names import TEAMS
from omni_runtime.process import EXIT_BAD_CONFIG, NodeSpec, split_ros_args

__all__ = ["GROUPINGS", "Supervisor", "group_nodes", "load_plan", "main"]

GROUPINGS = ("per-robot", "per-team", "per-node", "single")
_PR_SET_PDEATHSIG = 1


class PlanError(ValueError):
    """A plan file that cannot be run; the message says what is wrong."""


def load_plan(path: Path) -> tuple[list[NodeSpec], list[str]]:
    """Read a plan file into node specs and the ros args shared by every process."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise PlanError(f"{path}: cannot read plan: {err}") from err
    if not isinstance(data, dict) or not isinstance(data.get("nodes"), list):
        raise PlanError(f"{path}: a plan is a mapping with a list 'nodes'")
    specs = []
    for i, entry in enumerate(data["nodes"]):
        if not isinstance(entry, dict) or "cls" not in entry or "name" not in entry:
            raise PlanError(f"{path}: node {i} needs at least 'cls' and 'name'")
        unknown = set(entry) - {"cls", "name", "namespace", "parameters", "group"}
        if unknown:
            raise PlanError(f"{path}: node {i} has unknown keys {sorted(unknown)}")
        try:
            entry["cls"] = resolve(str(entry["cls"]))
        except ValueError as err:
            raise PlanError(f"{path}: node {i}: {err}") from err
        specs.append(NodeSpec(**entry))
    ros_args = [str(a) for a in data.get("ros_args", [])]
    return specs, ros_args


def group_nodes(specs: Sequence[NodeSpec], grouping: str) -> dict[str, list[NodeSpec]]:
    """Split node specs into processes by ``grouping`` (see module docstring)."""
    if grouping not in GROUPINGS:
        raise PlanError(f"grouping {grouping!r} is not one of {', '.join(GROUPINGS)}")
    groups: dict[str, list[NodeSpec]] = {}
    for spec in specs:
        team = spec.namespace.strip("/").split("/", 1)[0]
        if grouping == "single":
            key = "all"
        elif grouping == "per-team" and team in TEAMS:
            key = team
        elif grouping == "per-node":
            key = f"{spec.namespace.strip('/')}/{spec.name}".strip("/")
        else:
            key = spec.group or f"{spec.namespace.strip('/')}/{spec.name}".strip("/")
        groups.setdefault(key, []).append(spec)
    return groups


def write_plan(path: Path, group: str, specs: Sequence[NodeSpec], ros_args: Sequence[str] = (),
               executor: str = "lean") -> Path:
    """Write ``path``: the plan one process runs, ``python -m omni_runtime --plan PATH --group
    GROUP`` (the nodes of ``group``)."""
    path.write_text(yaml.safe_dump({"group": group, "ros_args": list(ros_args),
                                    "executor": executor, "nodes": [asdict(s) for s in specs]}))
    return path


def _child_setup(launcher_pid: int, batch: bool) -> None:
    """Child side of fork: die with the launcher; with ``batch``, the SCHED_BATCH policy
    (:class:`Supervisor`)."""
    _die_with_parent(launcher_pid)
    if batch:
        # Linux's; where it is refused or missing the process runs as it would without
        with contextlib.suppress(AttributeError, OSError):
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))


def batch_this_thread() -> Callable[[], None]:
    """Put the calling thread under SCHED_BATCH (:class:`Supervisor`), and with it every
    thread it starts from now on (an rclpy context's DDS threads inherit it as they are made);
    returns what puts the calling thread back under its policy of before. For the process that
    watches a lockstep match (omni-match's runner): its DDS threads, woken by every ground
    truth, preempted the simulator until they ran as its processes do. Instrumented (rclpy's
    publish of ``/sim/ground_truth`` in the simulator, one 20 s match each, this machine's slow
    hour): 955 us of wall time a tick against 150 us of CPU; 249 us with the runner under it."""
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except (AttributeError, OSError):  # not Linux, or refused: as it was
        return lambda: None

    def restore() -> None:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, *before)
    return restore


def _die_with_parent(launcher_pid: int) -> None:
    """Child side of fork: get SIGTERM when the launcher dies, even by SIGKILL. A launcher that
    died between the fork and the prctl would never send it: then the child exits at once."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass
    if os.getppid() != launcher_pid:
        os._exit(1)


@dataclass
class _Child:
    name: str
    plan: Path
    proc: subprocess.Popen[bytes] | None = None
    started: float = 0.0
    backoff: float = 0.2
    restart_at: float | None = None
    restarts: int = 0
    pids: list[int] = field(default_factory=list)
    participant_id: int | None = None


class Supervisor:
    """Starts one process per group, restarts the ones that die, stops them all on request.

    ``batch`` runs the processes under Linux's SCHED_BATCH policy: the scheduler takes them for
    CPU-bound work and does not let one that a message wakes preempt the one running. For a
    lockstep match (omni-match), whose pace is the CPU's and not the wall clock's: measured
    with ``bench/bench_match.py --duration 20 --grouping per-robot``, three pairs run in turn
    on a quiet machine, 0.66x, 0.57x, 0.52x under it against 0.55x, 0.55x, 0.47x without, and
    2.56-3.11 CPU s per sim s against 2.99-3.41 (last session's two pairs: 0.58x, 0.45x against
    0.49x, 0.49x). Not for a robot's processes that pace real motors.
    """

    def __init__(
        self,
        groups: Mapping[str, Sequence[NodeSpec]],
        ros_args: Sequence[str] = (),
        *,
        env: Mapping[str, str] | None = None,
        restart: bool = True,
        grace: float = 5.0,
        executor: str = "lean",
        log: Any = None,
        batch: bool = False,
    ) -> None:
        self._dir = Path(tempfile.mkdtemp(prefix="omni-launch-"))
        self._batch = batch
        self._env = dict(os.environ if env is None else env)
        self._env.pop(PARTICIPANT_ID_VAR, None)  # each child gets its own (_spawn)
        self._restart = restart
        self._grace = grace
        self._log = log or (lambda msg: print(f"[launch] {msg}", flush=True))
        self.failed: str | None = None
        self.exit_code = 0
        self.children: list[_Child] = []
        #: the participant ids given in turn (supervised_ids: one per process and spares)
        self.ids = supervised_ids(len(groups), self._env)
        self._ids = itertools.cycle(self.ids)
        for i, (name, specs) in enumerate(groups.items()):
            plan = write_plan(self._dir / f"group{i}.yaml", name, specs, ros_args, executor)
            self.children.append(_Child(name, plan))

    def _next_id(self) -> int | None:
        """The next DDS participant id of :attr:`ids` in turn that no live child holds, so a
        restarted process never gets its dead predecessor's; None (Fast DDS picks) when the
        live children hold them all."""
        held = {c.participant_id for c in self.children
                if c.proc is not None and c.proc.poll() is None}
        for _ in self.ids:
            pid = next(self._ids)
            if pid not in held:
                return pid
        return None

    def _spawn(self, child: _Child) -> None:
        cmd = [sys.executable, "-m", "omni_runtime", "--plan", str(child.plan),
               "--group", child.name]
        child.participant_id = self._next_id()
        env = self._env if child.participant_id is None else {
            **self._env, PARTICIPANT_ID_VAR: str(child.participant_id)}
        child.proc = subprocess.Popen(
            cmd, env=env,
            preexec_fn=functools.partial(_child_setup, os.getpid(), self._batch))
        child.started = time.monotonic()
        child.restart_at = None
        child.pids.append(child.proc.pid)

    def start(self) -> None:
        for child in self.children:
            self._spawn(child)
            self._log(f"started {child.name} (pid {child.proc.pid if child.proc else '?'})")

    def poll(self) -> None:
        """Restart dead processes when their back-off has passed; call this regularly."""
        now = time.monotonic()
        for child in self.children:
            if child.proc is None:
                continue
            code = child.proc.poll()
            if code is None:
                if now - child.started > 10.0:
                    child.backoff = 0.2
                continue
            if child.restart_at is None:
                how = f"signal {-code}" if code < 0 else f"exit code {code}"
                if code == EXIT_BAD_CONFIG:
                    self.failed = f"{child.name} refused its configuration ({how})"
                    self.exit_code = EXIT_BAD_CONFIG
                    self._log(self.failed)
                    child.proc = None
                    continue
                if not self._restart:
                    self.failed = f"{child.name} died ({how})"
                    self.exit_code = 1
                    self._log(self.failed)
                    child.proc = None
                    continue
                gone = remove_dead_segments() if code < 0 else 0
                self._log(f"{child.name} (pid {child.proc.pid}) died ({how}); "
                          f"restarting in {child.backoff:.1f} s"
                          + (f"; {gone} dead DDS segments removed" if gone else ""))
                child.restart_at = now + child.backoff
                child.backoff = min(child.backoff * 2.0, 2.0)
            elif now >= child.restart_at:
                child.restarts += 1
                self._spawn(child)
                self._log(f"restarted {child.name} (pid {child.proc.pid if child.proc else '?'})")

    def alive(self) -> bool:
        return any(c.proc is not None and c.proc.poll() is None for c in self.children)

    def stop(self) -> None:
        """SIGINT every process, SIGKILL what is left after the grace time; the recorder's
        process last, so that it records what the others send as they stop (their taps' last
        batches, :mod:`omni_runtime.tap`)."""
        last = [c for c in self.children if c.name == "recorder"]
        self._stop([c for c in self.children if c.name != "recorder"])
        self._stop(last)

    def _stop(self, children: Sequence[_Child]) -> None:
        procs = [c.proc for c in children if c.proc is not None and c.proc.poll() is None]
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + self._grace
        killed = False
        for proc in procs:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._log(f"pid {proc.pid} ignored SIGINT; killing it")
                proc.kill()
                proc.wait()
                killed = True
        if killed:  # their segments are left without an owner
            remove_dead_segments()


def _real_robot(args: argparse.Namespace) -> list[NodeSpec]:
    """The node specs of ``--board``: :func:`~omni_bringup.stack.real_robot_stack`."""
    from omni_bringup.stack import real_robot_stack
    from omni_runtime.names import parse_robot_namespace

    try:
        parse_robot_namespace(args.namespace)
    except ValueError as err:
        raise PlanError(f"--namespace: {err}") from None
    if not all(math.isfinite(v) for v in args.start):
        raise PlanError(f"--start {args.start}: three finite numbers are needed")
    return real_robot_stack(args.namespace, args.board, tuple(args.start), camera=args.camera,
                            play=args.play)


def main(argv: Sequence[str] | None = None) -> int:
    args_list, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="omni-launch", description=__doc__.split("\n")[0])
    parser.add_argument("plan", type=Path, nargs="?", help="plan file (YAML), see module docs")
    real = parser.add_argument_group("a real robot instead of a plan")
    real.add_argument("--board", metavar="PORT", help="the robot's motor-board serial port")
    real.add_argument("--namespace", default="/cyan/r1", help="the robot's namespace")
    real.add_argument("--camera", metavar="SOURCE",
                      help="capture device (0, /dev/video0) or video file for its vision")
    real.add_argument("--start", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                      metavar=("X", "Y", "THETA"), help="start pose, field frame (m, rad)")
    real.add_argument("--play", action="store_true",
                      help="also its kicker and Role Engine (it plays its assigned roles)")
    parser.add_argument("--grouping", default="per-robot", choices=GROUPINGS)
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID for every process (0-101)")
    parser.add_argument("--no-restart", action="store_true", help="do not restart dead processes")
    args = parser.parse_args(args_list)
    try:
        if (args.plan is None) == (args.board is None):
            raise PlanError("give a plan file or --board PORT (a real robot), not both")
        if args.plan is not None:
            specs, plan_args = load_plan(args.plan)
        else:
            specs, plan_args = _real_robot(args), []
        groups = group_nodes(specs, args.grouping)
    except PlanError as err:
        print(f"omni-launch: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    env = dict(os.environ)
    if args.domain_id is not None:
        if not 0 <= args.domain_id <= 101:
            print("omni-launch: --domain-id must be in 0..101", file=sys.stderr)
            return EXIT_BAD_CONFIG
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    supervisor = Supervisor(groups, [*plan_args, *ros_args], env=env,
                            restart=not args.no_restart)
    stopping = False

    def on_signal(_signum: int, _frame: Any) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    supervisor.start()
    while not stopping and supervisor.failed is None:
        supervisor.poll()
        time.sleep(0.05)
    supervisor.stop()
    return supervisor.exit_code


if __name__ == "__main__":
    sys.exit(main())
