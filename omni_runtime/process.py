"""Run a group of nodes in one process: one Context, one DDS participant, one LeanExecutor.

Used by ``omni-node`` (one node) and by the launcher (each process of a grouping). SIGINT and
SIGTERM stop the spin loop and destroy every node cleanly; a node that refuses its parameters ends
the process with exit code 2 and a one-line error, not a traceback.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from omni_runtime import intra, matching, tap
from omni_runtime.dds_profile import (
    PARTICIPANT_ID_VAR,
    PROFILE_VARS,
    participant_id_from_env,
    process_profile,
)
from omni_runtime.executor import LeanExecutor
from omni_runtime.node import OmniNode
from omni_runtime.params import ParameterError

__all__ = ["EXIT_BAD_CONFIG", "NodeSpec", "load_class", "run_nodes", "split_ros_args"]

EXIT_BAD_CONFIG = 2


@dataclass
class NodeSpec:
    """One node to create: its class (``module:Class``), name, namespace and parameters."""

    cls: str
    name: str
    namespace: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    group: str = ""


def split_ros_args(argv: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """A command line (default ``sys.argv[1:]``) as (own arguments, arguments after
    ``--ros-args``)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" not in args:
        return args, []
    i = args.index("--ros-args")
    return args[:i], args[i + 1:]


def load_class(path: str) -> type:
    """``"omni_kinematics.node:OdometryNode"`` -> the class."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ValueError(f"node class {path!r} is not of the form module:Class")
    cls: type = getattr(importlib.import_module(module_name), attr)
    return cls


def run_nodes(
    specs: Sequence[NodeSpec], ros_args: Sequence[str] = (), executor: str = "lean",
    intra_process: bool = True,
) -> int:
    """Create ``specs`` in a fresh context and spin until SIGINT/SIGTERM; return an exit code.

    ``executor`` is ``lean`` (:class:`LeanExecutor`) or ``stock`` (rclpy's
    ``SingleThreadedExecutor``, kept for benchmarks that compare the two). A node with a
    ``spin_period`` attribute (seconds; the recorder's ``batch_period``) gets rounds at most
    that often, each taking everything that arrived since: fewer wake-ups where latency costs
    nothing; and a last round after SIGINT, so nothing that arrived before it is left.

    ``intra_process`` hands messages between the process's nodes over directly, not through
    DDS (:mod:`omni_runtime.intra`), where there is more than one node and the executor is the
    lean one; ``OMNI_INTRA_PROCESS=0`` in the environment turns it off. The process's Fast DDS
    profile is :func:`omni_runtime.dds_profile.process_profile`'s: a shared-memory segment
    big enough for camera images, intra-process delivery's property, and the participant id
    the supervisor gives each process it starts. A profile the environment names is kept, with
    the property and the id added (one that cannot be parsed is used as it is: delivery stays
    off, said on stderr).

    The process has a tap (:mod:`omni_runtime.tap`), which a recorder may ask for the
    messages of the topics it records; ``OMNI_TAP=0`` in the environment turns it off. It
    reports what its endpoints are matched with (:mod:`omni_runtime.matching`), which a
    lockstep simulator waits for before it starts.
    """
    context = Context()
    intra_process = (intra_process and executor != "stock" and len(specs) > 1
                     and os.environ.get("OMNI_INTRA_PROCESS", "1") != "0")
    named = next((v for v in PROFILE_VARS if os.environ.get(v)), PROFILE_VARS[0])
    given = os.environ.get(named)
    try:  # the supervisor's, for this process alone (not for any child of it)
        participant_id = participant_id_from_env()
    except ValueError as err:
        print(f"warning: {err}; Fast DDS picks the id", file=sys.stderr, flush=True)
        participant_id = None
    os.environ.pop(PARTICIPANT_ID_VAR, None)
    try:
        profile = process_profile(given, intra_process=intra_process,
                                  participant_id=participant_id)
    except ValueError as err:
        print(f"warning: {err}; the profile is used as it is: intra-process delivery off, "
              "Fast DDS picks the participant id", file=sys.stderr, flush=True)
        intra_process = False
        profile = None
    if profile is not None:
        # read when the context's DDS participant is made (with the first node); the user's
        # value is put back after that, so that no child process inherits ours
        os.environ[named] = str(profile)
    if intra_process:
        intra.enable(context)
    taps = tap.enable(context) if os.environ.get("OMNI_TAP", "1") != "0" else None
    matches = matching.enable(context)
    rclpy.init(args=["omni", "--ros-args", *ros_args] if ros_args else None, context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    spinner = (SingleThreadedExecutor if executor == "stock" else LeanExecutor)(context=context)
    stopping = False

    def stop(_signum: int, _frame: Any) -> None:
        nonlocal stopping
        stopping = True
        spinner.wake()

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    nodes = []
    code = 0
    try:
        for spec in specs:
            cls = load_class(spec.cls)
            node = cls(spec.name, namespace=spec.namespace, context=context,
                       parameter_overrides=spec.parameters)
            nodes.append(node)
            spinner.add_node(node)
            if taps is not None and getattr(node, "TAPPED", False):
                taps.node_made(node.get_fully_qualified_name())
            if isinstance(node, OmniNode):
                matches.node_made(node)
            if profile is not None:
                if given is None:
                    os.environ.pop(named, None)
                else:
                    os.environ[named] = given
        period = max((float(getattr(n, "spin_period", 0.0)) for n in nodes), default=0.0)
        if period > 0.0 and isinstance(spinner, LeanExecutor):
            # each round takes everything that arrived since the last (seen: 16 a round, the
            # executor's fairness cap, lost ground truth at 300+ Hz on a quiet machine)
            spinner.max_take = 1_000_000
        while not stopping and context.ok():
            start = time.monotonic()
            spinner.spin_once(timeout_sec=0.5)
            rest = period - (time.monotonic() - start)
            if rest > 0.0 and not stopping:
                time.sleep(rest)
        if period > 0.0 and context.ok():
            spinner.spin_once(timeout_sec=0.0)  # what arrived before the signal
    except ParameterError as err:
        print(f"error: {err}", file=sys.stderr, flush=True)
        code = EXIT_BAD_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if taps is not None:
            taps.close()  # what the nodes published since the last batch
        matches.close()
        spinner.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    return code
