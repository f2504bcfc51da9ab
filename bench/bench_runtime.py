"""Cost of an idle node process: resident memory and CPU share of ``omni-node odometry``.

    python bench/bench_runtime.py [--seconds 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.machine import DOMAIN_ID  # noqa: E402


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def measure(seconds: float) -> dict[str, float]:
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", str(DOMAIN_ID)),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([sys.executable, "-m", "omni_bringup.node_main", "odometry",
                             "--namespace", "/cyan/r1"], env=env, cwd=ROOT)
    try:
        time.sleep(3.0)  # start-up and discovery are not idle
        cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
        time.sleep(seconds)
        cpu1, t1 = cpu_seconds(proc.pid), time.monotonic()
        return {"rss_mb": _rss_mb(proc.pid), "cpu_percent": 100.0 * (cpu1 - cpu0) / (t1 - t0)}
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    figures = measure(args.seconds)
    if args.json:
        print(json.dumps(figures))
    else:
        print(f"idle node process (omni-node odometry): {figures['rss_mb']:.1f} MB resident, "
              f"{figures['cpu_percent']:.2f} % of a core over {args.seconds:.0f} s "
              "(targets: < 80 MB, < 2 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
