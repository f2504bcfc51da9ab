"""``make match``: the largest end-to-end piece of omni-soccer that exists, until omni-match does.

omni-match (issue 7: recording, report, replay, parallel matches) is not built yet. Until then
this runs what exists, and says so. By default a refereed 4v4 game: the pybullet simulator with
eight omni-cameras, and for every robot, in its own process, vision, odometry, localization,
control, kicker and Role Engine, and for each team its world model and AI Core (cyan the full
role table, magenta the baseline opponent), in lockstep over Fast DDS; it prints the score, the
referee's commands and each robot's rotations per minute.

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

    python -m omni_bringup.match [--duration 60] [--opponent baseline] [--seed 1] [--json]
    python -m omni_bringup.match --section8 [--plant sim|model] [--grouping per-robot]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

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


def run(plant: str, grouping: str, seed: int, domain_id: int, timeout: float,
        sim_seconds: float) -> dict[str, Any]:
    import rclpy
    from omni_msgs.msg import GroundTruth, MotionStatus
    from rclpy.context import Context
    from rclpy.node import Node

    from omni_bringup.launcher import Supervisor, group_nodes
    from omni_runtime import qos
    from omni_runtime.executor import LeanExecutor

    tasks = _tasks()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    specs = _specs(plant, tasks, seed)
    os.environ.update(env)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    observer = Node("match_observer", context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(observer)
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


def play(grouping: str, seed: int, domain_id: int, duration: float, timeout: float,
         opponent: str, heads: int = 3) -> dict[str, Any]:
    """A 4v4 game: both teams' full stacks (cyan full, magenta ``opponent`` table) for
    ``duration`` s of sim time, refereed; returns score, the referee's command log and each
    robot's complete rotations per minute (chapter 6, Fig. 14b) from the ground truth.
    ``heads``: kicker heads the robots' behaviours use (3, or 1 for the comparison)."""
    import rclpy
    from omni_msgs.msg import GroundTruth, RefereeCommand, RefereeState
    from rclpy.context import Context
    from rclpy.node import Node

    from omni_bringup.launcher import Supervisor, group_nodes
    from omni_bringup.stack import robot_stack, sim_spec, team_stack
    from omni_runtime import qos
    from omni_runtime.executor import LeanExecutor
    from sim_bridge.world import default_robots

    lineup = default_robots()
    names = [f"/{s.key}" for s in lineup]
    # lockstep_timeout: on a loaded machine (seen: load 20 on 2 cores) a robot's stack took over
    # 2 s for a tick, the tick closed without its command and the game was no longer the same
    specs = [sim_spec(names, [s.pose for s in lineup], seed, half_length=max(duration, 1.0),
                      markers_rate=0.0, lockstep_timeout=10.0)]
    for ns, spec in zip(names, lineup, strict=True):
        specs += robot_stack(ns, spec.pose, play=True, heads=heads)
    specs += team_stack("cyan", ["r1", "r2", "r3", "r4"], table="full")
    specs += team_stack("magenta", ["r1", "r2", "r3", "r4"], table=opponent)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(env)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    observer = Node("match_observer", context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(observer)
    states: list[Any] = []
    commands: list[Any] = []
    observer.create_subscription(RefereeState, "/referee/state", states.append, qos.LATCHED)
    observer.create_subscription(RefereeCommand, "/referee/command", commands.append,
                                 qos.STREAM)
    turned: dict[str, float] = {}
    last_theta: dict[str, float] = {}

    def on_truth(msg: Any) -> None:  # complete rotations: the heading's total variation
        for r in msg.robots:
            key = f"{r.team}/{r.robot}"
            if key in last_theta:
                d = math.remainder(r.theta - last_theta[key], 2.0 * math.pi)
                turned[key] = turned.get(key, 0.0) + abs(d)
            last_theta[key] = r.theta

    observer.create_subscription(GroundTruth, "/sim/ground_truth", on_truth, qos.STREAM)
    supervisor = Supervisor(group_nodes(specs, grouping), env=env, restart=False,
                            log=lambda m: None)
    wall0 = time.monotonic()
    supervisor.start()

    def sim_now() -> float:
        return _sim_time(states)

    try:
        last = 0.0
        while (sim_now() < duration and time.monotonic() - wall0 < timeout
               and supervisor.failed is None):
            executor.spin_once(timeout_sec=0.05)
            supervisor.poll()
            now = time.monotonic()
            if states and now - last > 5.0:
                last = now
                st = states[-1]
                print(f"  sim {sim_now():6.1f} s | wall {now - wall0:5.1f} s | cyan "
                      f"{st.score_cyan} : {st.score_magenta} magenta", flush=True)
    finally:
        supervisor.stop()
        observer.destroy_node()
        context.try_shutdown()
    if supervisor.failed:
        raise RuntimeError(supervisor.failed)
    if not states:
        raise RuntimeError("no referee state arrived: the simulator did not run")
    wall = time.monotonic() - wall0
    names_of = {v: k for k, v in vars(RefereeCommand).items()
                if k.isupper() and not k.startswith("TEAM_") and isinstance(v, int)}
    teams = {RefereeCommand.TEAM_CYAN: "cyan", RefereeCommand.TEAM_MAGENTA: "magenta"}
    log = [(round(_sim_time([c]), 2),
            names_of.get(c.command, str(c.command)), teams.get(c.team, "")) for c in commands]
    st = states[-1]
    minutes = max(sim_now(), 1e-9) / 60.0
    rpm = {k: v / (2.0 * math.pi) / minutes for k, v in sorted(turned.items())}
    return {"sim_seconds": sim_now(), "wall_seconds": wall, "real_time_factor": sim_now() / wall,
            "score": {"cyan": st.score_cyan, "magenta": st.score_magenta},
            "opponent": opponent, "grouping": grouping, "heads": heads,
            "rotations_per_minute": rpm, "referee": log}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="make match", description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--section8", action="store_true",
                        help="instead of the game: the chapter's section 8 experiments")
    parser.add_argument("--duration", type=float, default=60.0, help="game length, sim s")
    parser.add_argument("--opponent", default="baseline", choices=("full", "conservative",
                                                                   "baseline"))
    parser.add_argument("--plant", default="sim", choices=("sim", "model"),
                        help="sim: pybullet + vision + localization; model: eq. 15 + noise")
    parser.add_argument("--grouping", default="per-robot",
                        choices=("per-robot", "per-node", "single"))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=90)
    parser.add_argument("--timeout", type=float, default=None,
                        help="wall seconds at most (default: 10 x the game, 300 for section 8)")
    parser.add_argument("--sim-seconds", type=float, default=30.0, help="sim seconds at most")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if not 0 <= args.domain_id <= 101:
        parser.error("--domain-id must be in 0..101")
    if args.timeout is None:
        args.timeout = 300.0 if args.section8 else 10.0 * args.duration + 60.0
    if not args.section8:
        print("omni-match (issue 7: recording, report, replay) is not built yet. Running the "
              f"largest end-to-end piece that exists:\na {args.duration:.0f} s 4v4 game, cyan "
              f"(full team) vs magenta ({args.opponent}), both teams' whole stacks, lockstep.",
              flush=True)
        try:
            game = play(args.grouping, args.seed, args.domain_id, args.duration, args.timeout,
                        args.opponent)
        except RuntimeError as err:
            print(f"match failed: {err}", file=sys.stderr)
            return 1
        if args.json:
            print(json.dumps(game, indent=2))
        else:
            print(f"final score: cyan {game['score']['cyan']} : {game['score']['magenta']} "
                  f"magenta ({game['sim_seconds']:.1f} s in {game['wall_seconds']:.0f} s wall, "
                  f"{game['real_time_factor']:.2f}x real time)")
            print("referee:")
            for t, name, team in game["referee"]:
                print(f"  {t:7.2f} s  {name} {team}")
            rpm = game["rotations_per_minute"]
            print("complete rotations per minute: " + ", ".join(
                f"{k} {v:.1f}" for k, v in rpm.items()))
        return 0
    stack = ("the pybullet simulator with 8 omni-cameras; per robot vision, odometry, "
             "localization\nand control" if args.plant == "sim" else
             "the eq. 15 model bridge with the chapter's feedback noise; per robot odometry\n"
             "and control")
    print(f"The chapter's section 8 experiments: {stack}, each robot its own process,\nin "
          "lockstep.", flush=True)
    try:
        summary = run(args.plant, args.grouping, args.seed, args.domain_id, args.timeout,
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
