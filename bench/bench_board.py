"""``omni-calibrate --plant board`` through the motor-board driver against ``omni-board-emulator``
(a robot with known alpha, beta and J on a pseudo-terminal): how close the fit comes in real time.
Prints figures, asserts nothing.

    python bench/bench_board.py [--runs 1] [--domain-id 16] [--json]

In lockstep on the model (tests/system/test_motion_loop.py) the fit is within 2 %. In real time
the step reaches the motors one serial round trip after the odometry the plant answered, and on a
loaded machine the host's commands can stall: the fit does not model either, so its error grows
with the machine's load (printed beside the figures).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from motor_board.emulator import spawn, stop
from omni_kinematics.geometry import RobotParams

TRUTH = RobotParams(alpha=3.1, beta=19.0, J=0.8)


def run_once(domain_id: int) -> dict[str, Any]:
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


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--domain-id", type=int, default=16)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not 0 <= args.domain_id <= 101 or args.runs < 1:
        parser.error("--domain-id in 0..101 and --runs >= 1 are needed")
    results = [run_once(args.domain_id) for _ in range(args.runs)]
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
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
