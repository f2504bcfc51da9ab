"""The robot on ``omni-board-emulator`` through the motor-board driver, in real time: the chapter's
1 m line run by ``omni-launch --board`` (figures on the emulator's ground truth), and
``omni-calibrate --plant board`` on a robot with known alpha, beta and J. Prints figures,
asserts nothing.

    python bench/bench_board.py [--runs 1] [--domain-id 101] [--json]

In lockstep on the model (tests/system/test_motion_loop.py) the calibration is within 2 %. In
real time the step reaches the motors one serial round trip after the odometry the plant
answered, and on a loaded machine the host's commands can stall: the fit models neither, so its
error grows with the machine's load (printed beside the figures). The line is closed-loop and
hardly minds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from bench.machine import DOMAIN_ID
from motor_board.emulator import spawn, stop
from omni_kinematics.geometry import RobotParams

TRUTH = RobotParams(alpha=3.1, beta=19.0, J=0.8)


def calibrate_once(domain_id: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="bench-board-") as tmp:
        d = Path(tmp)
        params, link, out = d / "robot.yaml", d / "board", d / "gains.yaml"
        params.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
            "robot": {"alpha": TRUTH.alpha, "beta": TRUTH.beta, "J": TRUTH.J}}}}))
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        emulator = spawn(link, "--params-file", str(params), env=env)
        load0, wall0 = os.getloadavg()[0], time.monotonic()
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "omni_control.calibrate", "--plant", "board", "--port",
                 str(link), "--out", str(out), "--png", str(d / "fig7.png"), "--m", "20"],
                env=env, capture_output=True, text=True, timeout=300)
        finally:
            stop(emulator)
        if proc.returncode != 0:
            return {"error": proc.stderr.strip().splitlines()[-1:] or ["failed"]}
        v = yaml.safe_load(out.read_text())["/**"]["ros__parameters"]
        return {"alpha": v["robot.alpha"], "beta": v["robot.beta"], "J": v["robot.J"],
                "alpha_error": v["robot.alpha"] / TRUTH.alpha - 1.0,
                "beta_error": v["robot.beta"] / TRUTH.beta - 1.0,
                "J_error": v["robot.J"] / TRUTH.J - 1.0,
                "wall_s": time.monotonic() - wall0,
                "load": (load0 + os.getloadavg()[0]) / 2.0}


def line_once(domain_id: int, timeout: float = 120.0) -> dict[str, Any]:
    """The 1 m line from (-0.5, 0) to (0.5, 0): emulator, ``omni-launch --board``, a goal."""
    import rclpy
    from omni_msgs.msg import MotionGoal, MotionStatus, Waypoint
    from rclpy.context import Context
    from rclpy.node import Node

    from omni_runtime import qos
    from omni_runtime.executor import LeanExecutor

    start, ns = (-0.5, 0.0, 0.0), "/cyan/r1"
    with tempfile.TemporaryDirectory(prefix="bench-board-") as tmp:
        link, log = Path(tmp) / "board", Path(tmp) / "truth.jsonl"
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        emulator = spawn(link, "--pose", *map(str, start), "--truth-log", str(log), env=env)
        launcher = subprocess.Popen(
            [sys.executable, "-m", "omni_bringup.launcher", "--board", str(link), "--namespace",
             ns, "--start", *map(str, start), "--no-restart"], env=env)
        context = Context()
        rclpy.init(context=context, domain_id=domain_id)
        node = Node("bench_board", context=context)
        executor = LeanExecutor(context=context)
        executor.add_node(node)
        reached: list[float] = []

        def on_status(msg: Any) -> None:
            if msg.status == MotionStatus.REACHED and msg.goal_id == 1:
                reached.append(time.monotonic())

        node.create_subscription(MotionStatus, f"{ns}/motion_status", on_status, qos.STATE)
        goal = node.create_publisher(MotionGoal, f"{ns}/motion_goal", qos.LATCHED)
        goal.publish(MotionGoal(goal_id=1, type=MotionGoal.LINE,
                                waypoints=[Waypoint(x=start[0] + 1.0, y=start[1])],
                                heading_mode=MotionGoal.HEADING_HOLD))
        wall0 = time.monotonic()
        try:
            while not reached and time.monotonic() - wall0 < timeout:
                executor.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
        finally:  # the board first: its last ground truth is of the robot under control
            stop(emulator)
            launcher.send_signal(signal.SIGINT)
            launcher.wait(timeout=30)
            node.destroy_node()
            context.try_shutdown()
        if not reached:
            return {"error": f"no REACHED within {timeout:.0f} s"}
        path = [json.loads(line) for line in log.read_text().splitlines()]
        moved = [r for r in path if r["x"] > start[0] + 0.005]
        t0 = moved[0]["t"] if moved else 0.0
        return {"max_deviation_m": max(abs(r["y"]) for r in path),
                "final_error_m": math.hypot(path[-1]["x"] - start[0] - 1.0, path[-1]["y"]),
                "max_heading_rad": max(abs(r["theta"]) for r in path),
                "reached_after_s": reached[0] - wall0, "moving_s": path[-1]["t"] - t0,
                "load": os.getloadavg()[0]}


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not 0 <= args.domain_id <= 101 or args.runs < 1:
        parser.error("--domain-id in 0..101 and --runs >= 1 are needed")
    lines = [line_once(args.domain_id) for _ in range(args.runs)]
    results = [calibrate_once(args.domain_id) for _ in range(args.runs)]
    if args.json:
        print(json.dumps({"line": lines, "calibrate": results}, indent=2))
        return 0
    print("1 m line through omni-launch --board on omni-board-emulator (the lockstep simulator "
          "test's bounds: 4 cm deviation, 3 cm final)")
    for r in lines:
        if "error" in r:
            print(f"  failed: {r['error']}")
            continue
        print(f"  max deviation {r['max_deviation_m'] * 100:.2f} cm, final error "
              f"{r['final_error_m'] * 100:.2f} cm, max heading {r['max_heading_rad']:.4f} rad, "
              f"REACHED {r['reached_after_s']:.1f} s after the goal, load average "
              f"{r['load']:.1f}")
    print(f"omni-calibrate --plant board on omni-board-emulator (true alpha {TRUTH.alpha}, "
          f"beta {TRUTH.beta}, J {TRUTH.J})")
    for r in results:
        if "error" in r:
            print(f"  failed: {r['error']}")
            continue
        print(f"  alpha {r['alpha']:.3f} ({r['alpha_error'] * 100:+.1f} %)  beta {r['beta']:.2f} "
              f"({r['beta_error'] * 100:+.1f} %)  J {r['J']:.3f} ({r['J_error'] * 100:+.1f} %)  "
              f"{r['wall_s']:.0f} s wall, load average {r['load']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
