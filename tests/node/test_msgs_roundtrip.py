"""Every custom message type crosses Fast DDS between two processes with every field intact."""

from __future__ import annotations

import random
import subprocess
import sys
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
        for cls, pub in zip(types, pubs, strict=True):
            msgs = [_fill(cls, rng) for _ in range(3)]
            sent.append(msgs)
            for msg in msgs:
                pub.publish(msg)
        for cls, inbox, msgs in zip(types, inboxes, sent, strict=True):
            got = inbox.wait_count(3, timeout=20.0)
            assert got == msgs, f"{cls.__name__} changed on the way"
    finally:
        echo.terminate()
        echo.wait(timeout=10)


def _fill(cls: type, rng: random.Random) -> object:
    from omni_runtime.messages import fill_message

    msg = fill_message(cls, rng)
    # A filled message must differ from the default, or the test would prove nothing.
    assert msg != cls(), cls.__name__
    return msg
