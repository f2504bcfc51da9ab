"""Lockstep bookkeeping: tick matching, holding, watchdog zeroing, refusing bad voltages."""

from __future__ import annotations

import math

import pytest

from sim_bridge.lockstep import Lockstep


def test_ready_only_when_every_robot_answered_this_tick() -> None:
    ls = Lockstep(["a", "b"], dt=0.01, u_max=24.0)
    assert not ls.ready()
    assert ls.command("a", 0.0, [1.0, 2.0, 3.0])
    assert not ls.ready() and ls.missing() == ["b"]
    assert ls.command("b", 0.0, [0.0, 0.0, 0.0])
    assert ls.ready()
    out = ls.advance()
    assert out == {"a": (1.0, 2.0, 3.0), "b": (0.0, 0.0, 0.0)}
    assert ls.tick == 1 and math.isclose(ls.time, 0.01)
    assert not ls.ready()


def test_stale_and_bad_commands_are_refused_and_counted() -> None:
    ls = Lockstep(["a"], dt=0.01, u_max=24.0)
    ls.command("a", 0.0, [1.0, 1.0, 1.0])
    ls.advance()
    assert not ls.command("a", 0.0, [5.0, 5.0, 5.0])  # answers tick 0, now tick 1
    assert not ls.command("a", 0.01, [math.nan, 0.0, 0.0])
    assert not ls.command("a", 0.01, [math.inf, 0.0, 0.0])
    assert not ls.command("a", 0.01, [1.0, 2.0])
    assert not ls.command("zz", 0.01, [1.0, 2.0, 3.0])
    assert sum(ls.rejected.values()) == 5
    assert ls.advance()["a"] == (1.0, 1.0, 1.0), "a refused command changed the voltages"


def test_voltages_are_clipped_to_u_max() -> None:
    ls = Lockstep(["a"], dt=0.01, u_max=24.0)
    ls.command("a", 0.0, [100.0, -100.0, 3.0])
    assert ls.advance()["a"] == (24.0, -24.0, 3.0)


def test_watchdog_zeroes_after_150_ms_of_sim_time_without_commands() -> None:
    ls = Lockstep(["a"], dt=0.01, u_max=24.0, watchdog=0.15)
    ls.command("a", 0.0, [4.0, 4.0, 4.0])
    held = [ls.advance()["a"] for _ in range(15)]  # ticks 0..14 close; last command at t=0
    assert held[0] == (4.0, 4.0, 4.0) and held[14] == (4.0, 4.0, 4.0)
    assert ls.advance()["a"] == (0.0, 0.0, 0.0)  # t = 0.15 s: zeroed
    assert list(ls.zeroed()) == ["a"]
    ls.command("a", ls.time, [1.0, 1.0, 1.0])
    assert ls.advance()["a"] == (1.0, 1.0, 1.0) and list(ls.zeroed()) == []


def test_realtime_takes_any_stamp() -> None:
    ls = Lockstep(["a"], dt=0.01, u_max=24.0)
    assert ls.command("a", 123.0, [1.0, 0.0, 0.0], any_tick=True)


def test_bad_construction() -> None:
    with pytest.raises(ValueError, match="dt"):
        Lockstep(["a"], dt=0.0, u_max=24.0)
    with pytest.raises(ValueError, match="unique"):
        Lockstep(["a", "a"], dt=0.01, u_max=24.0)
