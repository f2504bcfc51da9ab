"""The radio half of a team link: a process of its own, the only one of a host on the network.

:class:`team_link.node.TeamLinkNode` starts it as a child (``python -m team_link.radio``) and
talks to it over its stdin and stdout in frames (:func:`write_frame`, :func:`read_frame`): a
kind byte, a 4-byte big-endian length, the data. It joins the radio domain (``ROS_DOMAIN_ID``
and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` of its environment, without the host's loopback-only
Fast DDS profile) and only relays:

- ``E`` from the node: a CDR-serialized ``omni_msgs/SignedEnvelope``, published on the side's
  send topic; ``E`` to the node: every envelope heard on the side's hear topic, as it came;
- ``U`` to the node: the name of a carried topic on which a plain, unsigned message was heard
  on the radio (counted and dropped by the node).

It holds no key and has no publisher on the host's local domain: whatever takes it over can
neither sign nor reach a motor. Why a process of its own: Fast DDS takes its transports from
one profile per process, and the host's processes must use the loopback-only one
(:func:`team_link.core.localhost_profile`), which would keep this half off the network.
"""

from __future__ import annotations

import argparse
import importlib
import struct
import sys
import threading
from collections.abc import Callable, Sequence
from typing import IO, Any

import rclpy
from omni_msgs.msg import SignedEnvelope
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from omni_runtime.executor import LeanExecutor

__all__ = ["ENVELOPE", "PLAIN", "RADIO", "main", "message_type", "radio_topics", "read_frame",
           "write_frame"]

ENVELOPE = b"E"
PLAIN = b"U"
_HEADER = struct.Struct(">cI")
_MAX_FRAME = 1 << 24  # 16 MiB: far above any envelope; a longer one is a broken stream

#: QoS of the radio: like a real radio, the newest samples, no retransmission (the link repeats
#: latched state itself); a reliable writer still matches.
RADIO = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20,
                   reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.VOLATILE)


def message_type(type_name: str) -> type:
    """``"omni_msgs/msg/LocalWorld"`` -> the message class."""
    package, _, name = type_name.partition("/msg/")
    cls: type = getattr(importlib.import_module(f"{package}.msg"), name)
    return cls


def radio_topics(team: str) -> tuple[str, str]:
    """(downlink, uplink) topic names of ``team`` on the radio domain."""
    return f"/{team}/team_link/downlink", f"/{team}/team_link/uplink"


def write_frame(out: IO[bytes], kind: bytes, data: bytes) -> None:
    out.write(_HEADER.pack(kind, len(data)) + data)
    out.flush()


def read_frame(src: IO[bytes]) -> tuple[bytes, bytes] | None:
    """The next (kind, data), or None at the end of the stream; ValueError if it is broken."""
    head = src.read(_HEADER.size)
    if len(head) < _HEADER.size:
        return None
    kind, size = _HEADER.unpack(head)
    if size > _MAX_FRAME:
        raise ValueError(f"frame of {size} bytes; at most {_MAX_FRAME}")
    data = src.read(size)
    if len(data) < size:
        return None
    return kind, data


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m team_link.radio",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--team", required=True)
    parser.add_argument("--side", required=True, choices=("robot", "ground"))
    parser.add_argument("--name", required=True, help="node name on the radio")
    parser.add_argument("--plain", nargs="*", default=[], metavar="TOPIC=TYPE",
                        help="carried topics to watch for plain messages")
    args = parser.parse_args(argv)
    out = sys.stdout.buffer
    lock = threading.Lock()

    def tell(kind: bytes, data: bytes) -> None:
        with lock:
            write_frame(out, kind, data)

    context = Context()
    rclpy.init(args=["team_link_radio"], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node = Node(args.name, context=context)
    down, up = radio_topics(args.team)
    send, hear = (up, down) if args.side == "robot" else (down, up)
    pub = node.create_publisher(SignedEnvelope, send, RADIO)
    def heard(raw: Any) -> None:  # raw=True: the serialized bytes
        tell(ENVELOPE, bytes(raw))

    node.create_subscription(SignedEnvelope, hear, heard, RADIO, raw=True)
    def plain(topic: str) -> Callable[[bytes], None]:
        return lambda _raw: tell(PLAIN, topic.encode())

    for item in args.plain:
        topic, _, type_name = item.partition("=")
        node.create_subscription(message_type(type_name), topic, plain(topic), RADIO, raw=True)
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=lambda: _spin(executor, context), daemon=True)
    spinner.start()
    try:
        while (frame := read_frame(sys.stdin.buffer)) is not None:  # EOF: the node is gone
            kind, data = frame
            if kind == ENVELOPE:
                pub.publish(data)
    except (ValueError, KeyboardInterrupt):
        pass
    finally:
        context.try_shutdown()
        spinner.join(timeout=2.0)
        executor.shutdown(timeout_sec=0.5)
        node.destroy_node()
    return 0


def _spin(executor: LeanExecutor, context: Context) -> None:
    while context.ok():
        try:
            executor.spin_once(timeout_sec=0.2)
        except Exception:  # shutdown races: the context went away under the wait
            if context.ok():
                raise
            return


if __name__ == "__main__":
    sys.exit(main())
