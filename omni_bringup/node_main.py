"""``omni-node NAME [--name N] [--namespace NS] [--ros-args ...]``: run one node alone.

NAME is a short name of :mod:`omni_bringup.registry` (``omni-node --list`` shows them) or a
``module:Class`` path. Everything after ``--ros-args`` goes to ROS as usual
(``-p key:=value``, ``--params-file FILE``, ``-r __ns:=/cyan/r1``, ``--log-level debug``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from omni_bringup.registry import NODES, resolve
from omni_runtime.process import EXIT_BAD_CONFIG, NodeSpec, run_nodes, split_ros_args


def main(argv: Sequence[str] | None = None) -> int:
    args_list, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog="omni-node", description=__doc__.split("\n")[0])
    parser.add_argument("node", nargs="?", help="node short name or module:Class")
    parser.add_argument("--name", help="node name (default: the short name)")
    parser.add_argument("--namespace", default="", help="namespace, e.g. /cyan/r1")
    parser.add_argument("--list", action="store_true", help="list the node short names")
    args = parser.parse_args(args_list)
    if args.list or not args.node:
        for name, path in sorted(NODES.items()):
            print(f"{name:24s} {path}")
        return 0
    try:
        cls = resolve(args.node)
    except ValueError as err:
        print(f"omni-node: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    name = args.name or args.node.rpartition(":")[2].lower()
    return run_nodes([NodeSpec(cls=cls, name=name, namespace=args.namespace)], ros_args)


if __name__ == "__main__":
    sys.exit(main())
