"""Every custom message type crosses Fast DDS between two processes with every field intact."""

from __future__ import annotations

import functools
import random
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from omni_runtime.messages import message_types
from omni_runtime.testing import RosHarness

ECHO = Path(__file__).with_name("echo_all.py")


def test_every_custom_message_round_trips_between_processes(ros: RosHarness) -> None:
    types = [*message_types("omni_msgs"), *message_types("tf2_msgs")]
    assert len(types) >= 26, [t.__name__ for t in types]
    rng = random.Random(20261213)
    echo = subprocess.Popen([sys.executable, str(ECHO)], env=ros.env())
    try:
        pubs: list[Any] = []
        inboxes: list[Any] = []
        sent: list[list[object]] = []
        for cls in types:
            pubs.append(ros.publisher(cls, f"/roundtrip/{cls.__name__}"))
            inboxes.append(ros.subscribe(cls, f"/roundtrip/{cls.__name__}/echo"))
        for pub in pubs:
            ros.wait_for_subscribers(pub, timeout=20.0)
        for cls in types:
            ros.wait_for_publishers(f"/roundtrip/{cls.__name__}/echo", timeout=20.0)
        # a default message each way first, resent until its echo is back: the echo's writer
        # may not have matched our reader yet when ours has matched its (seen: the first of
        # three lost in a fresh clone's run of the whole suite)
        for cls, pub, inbox in zip(types, pubs, inboxes, strict=True):
            end = time.monotonic() + 20.0
            while not inbox.messages:
                assert time.monotonic() < end, f"no echo of a {cls.__name__} in 20 s"
                pub.publish(cls())
                ros.spin_for(0.25)
        for cls, pub in zip(types, pubs, strict=True):
            msgs = [_fill(cls, rng) for _ in range(3)]
            sent.append(msgs)
            for msg in msgs:
                pub.publish(msg)
        for cls, inbox, msgs in zip(types, inboxes, sent, strict=True):
            ros.spin_until(functools.partial(_has_three, inbox, cls), timeout=20.0,
                           what=f"3 filled {cls.__name__} echoes")
            assert _filled(inbox.messages, cls) == msgs, f"{cls.__name__} changed on the way"
    finally:
        echo.terminate()
        echo.wait(timeout=10)


def _has_three(inbox: Any, cls: type) -> bool:
    return len(_filled(inbox.messages, cls)) >= 3


def _filled(messages: list[Any], cls: type) -> list[Any]:
    """The echoes but those of the warm-up (default) messages."""
    default = cls()
    return [m for m in messages if m != default]


def _fill(cls: type, rng: random.Random) -> object:
    from omni_runtime.messages import fill_message

    msg = fill_message(cls, rng)
    # A filled message must differ from the default, or the test would prove nothing.
    assert msg != cls(), cls.__name__
    return msg
