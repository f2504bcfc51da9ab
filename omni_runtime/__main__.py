"""Process entry of the launcher: ``python -m omni_runtime --plan GROUP.yaml --group NAME``."""

from __future__ import annotations

import argparse
import sys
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
    return run_nodes(specs, data.get("ros_args", []), executor=data.get("executor", "lean"))


if __name__ == "__main__":
    sys.exit(main())
