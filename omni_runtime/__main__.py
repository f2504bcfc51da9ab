"""Process entry of the launcher: ``python -m omni_runtime --plan GROUP.yaml --group NAME``.

With ``OMNI_PROFILE=DIR`` in the environment the process runs under :mod:`cProfile` and writes
``DIR/<group>.prof`` (``/`` in the group name as ``.``; times are the main thread's CPU time,
not wall time, so a loaded machine does not inflate them) when it stops cleanly: how the CPU
figures of ``bench/bench_match.py`` were taken apart per function
(``python -m pstats DIR/sim.prof``).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import sys
import time
from pathlib import Path

import yaml

from omni_runtime.process import EXIT_BAD_CONFIG, NodeSpec, run_nodes


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m omni_runtime")
    parser.add_argument("--plan", type=Path, required=True)
    parser.add_argument("--group", required=True, help="group name (for ps and logs)")
    args = parser.parse_args()
    try:
        data = yaml.safe_load(args.plan.read_text())
        specs = [NodeSpec(**entry) for entry in data["nodes"]]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        print(f"error: group {args.group}: bad plan {args.plan}: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    ros_args, executor = data.get("ros_args", []), data.get("executor", "lean")
    out = os.environ.get("OMNI_PROFILE")
    if not out:
        return run_nodes(specs, ros_args, executor=executor)
    profiler = cProfile.Profile(time.thread_time)  # CPU of the spinning thread, not wall
    code = profiler.runcall(run_nodes, specs, ros_args, executor=executor)
    Path(out).mkdir(parents=True, exist_ok=True)
    profiler.dump_stats(Path(out) / f"{args.group.strip('/').replace('/', '.')}.prof")
    return code


if __name__ == "__main__":
    sys.exit(main())
