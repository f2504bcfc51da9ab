"""Core tests of omni_kicker.heads: head choice (chapter 6), the kick sequence, pass power."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omni_kicker.heads import (
    FireCommand,
    HeadReading,
    KickerConfig,
    KickerReading,
    KickSequence,
    Mode,
    Phase,
    Request,
    choose_head,
    handler_head,
    head_angles,
    pass_power,
    pass_speed,
    power_for_speed,
)
from omni_kinematics.geometry import wrap_angle

CFG = KickerConfig()


def _reading(ball: int | None = None, charged: tuple[bool, bool, bool] = (True, True, True),
             kicks: int = 0, held: bool = False) -> KickerReading:
    heads = tuple(HeadReading(charged=charged[i], ball_present=ball == i) for i in range(3))
    return KickerReading(heads=heads, ball_head=ball if held else None,  # type: ignore[arg-type]
                         kicks=kicks)


# --- head choice -------------------------------------------------------------------------------


@pytest.mark.parametrize(("heads", "limit"), [(3, math.pi / 3), (1, math.pi)])
def test_the_head_chosen_turns_least_all_round_the_circle(heads: int, limit: float) -> None:
    angles = head_angles(heads)
    for heading in np.linspace(-math.pi, math.pi, 37):
        for direction in np.linspace(-2 * math.pi, 2 * math.pi, 145):
            c = choose_head(float(heading), float(direction), heads)
            assert abs(c.turn) <= limit + 1e-9
            # after the turn the head points along the direction
            assert abs(wrap_angle(heading + c.turn + angles[c.head] - direction)) < 1e-9
            assert abs(wrap_angle(c.heading - heading - c.turn)) < 1e-9
            # and no other head would turn less
            for a in angles:
                assert abs(c.turn) <= abs(wrap_angle(direction - a - heading)) + 1e-9


def test_three_heads_turn_a_third_of_one_head_on_average() -> None:
    """The chapter: 5 rotations a minute with one head, 2 with three (60 % less)."""
    dirs = np.linspace(-math.pi, math.pi, 3601)[:-1]
    one = np.mean([abs(choose_head(0.0, float(d), 1).turn) for d in dirs])
    three = np.mean([abs(choose_head(0.0, float(d), 3).turn) for d in dirs])
    assert one == pytest.approx(math.pi / 2, rel=1e-3)
    assert three == pytest.approx(math.pi / 6, rel=1e-3)
    assert 1.0 - three / one == pytest.approx(2.0 / 3.0, rel=1e-3)


def test_head_choice_by_hand() -> None:
    c = choose_head(0.0, math.pi / 2, 3)  # 90 deg: head 1 (120 deg) turning -30 deg
    assert (c.head, c.heading, c.turn) == (1, pytest.approx(-math.pi / 6),
                                           pytest.approx(-math.pi / 6))
    assert choose_head(0.0, 0.0, 3).head == 0
    assert choose_head(0.0, -2.0 * math.pi / 3, 3).head == 2
    only0 = choose_head(0.0, math.pi / 2, 3, usable=[0])
    assert (only0.head, only0.turn) == (0, pytest.approx(math.pi / 2))
    assert choose_head(0.0, math.pi / 2, 1).turn == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("call", [
    lambda: head_angles(2),
    lambda: choose_head(math.nan, 0.0),
    lambda: choose_head(0.0, math.inf),
    lambda: choose_head(0.0, 0.0, 3, usable=[3]),
    lambda: choose_head(0.0, 0.0, 1, usable=[1]),
    lambda: choose_head(0.0, 0.0, 3, usable=[]),
])
def test_head_choice_refuses_bad_input(call: object) -> None:
    with pytest.raises(ValueError, match="invalid"):
        call()  # type: ignore[operator]


# --- power --------------------------------------------------------------------------------------


def test_pass_power_from_distance_and_arrival_speed() -> None:
    assert power_for_speed(4.0) == pytest.approx(0.5)
    assert power_for_speed(8.0) == 1.0 and power_for_speed(0.0) == 0.0
    # v = sqrt(1^2 + 2 * 0.3 * 5) = 2 m/s -> 2 / 8
    assert pass_speed(5.0, 1.0) == pytest.approx(2.0)
    assert pass_power(5.0, 1.0) == pytest.approx(0.25)
    assert pass_power(0.0, 8.0) == pytest.approx(1.0)
    assert pass_power(10.0, 0.0, decel=0.8, kick_speed_max=4.0) == pytest.approx(1.0)
    # a ball kicked at that power rolls out exactly to the receiver at the arrival speed
    v0, a, d, va = pass_power(7.0, 1.5) * 8.0, 0.3, 7.0, 1.5
    assert v0 * v0 - 2 * a * d == pytest.approx(va * va)


@pytest.mark.parametrize("call", [
    lambda: power_for_speed(8.5),
    lambda: power_for_speed(-0.1),
    lambda: power_for_speed(math.nan),
    lambda: pass_speed(-1.0, 1.0),
    lambda: pass_speed(1.0, math.inf),
    lambda: pass_power(120.0, 1.0),
    lambda: pass_power(5.0, 1.0, decel=-0.3),
])
def test_power_refuses_bad_input(call: object) -> None:
    with pytest.raises(ValueError, match=r"invalid|needs"):
        call()  # type: ignore[operator]


# --- requests and config -----------------------------------------------------------------------


@pytest.mark.parametrize("kw", [
    {"direction": math.nan}, {"direction": math.inf}, {"power": -0.1}, {"power": 1.01},
    {"power": math.nan}, {"mode": 2}, {"request_id": 0}, {"request_id": 2**32},
    {"request_id": True}, {"request_id": 1.0},
])
def test_bad_requests_are_refused(kw: dict[str, object]) -> None:
    args: dict[str, object] = {"request_id": 1, "direction": 0.0, "power": 0.5,
                               "mode": Mode.KICK}
    args.update(kw)
    with pytest.raises(ValueError, match="invalid"):
        Request(**args)  # type: ignore[arg-type]


def test_a_request_wraps_its_direction_and_takes_the_mode_as_int() -> None:
    r = Request(request_id=5, direction=3 * math.pi + 0.1, power=1.0, mode=1)  # type: ignore[arg-type]
    assert r.direction == pytest.approx(-math.pi + 0.1) and r.mode is Mode.PASS


@pytest.mark.parametrize("kw", [{"heads": 2}, {"heads": 0}, {"aim_tolerance": 0.0},
                                {"timeout": math.nan}, {"handler_far": 0.5}])
def test_bad_config_is_refused(kw: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=r"invalid|must"):
        KickerConfig(**kw)  # type: ignore[arg-type]


# --- the sequence -------------------------------------------------------------------------------


def test_the_sequence_end_to_end_on_scripted_inputs() -> None:
    req = Request(request_id=7, direction=math.pi / 2, power=0.6)
    seq = KickSequence(req, CFG, start=10.0)
    # no ball: the aim is for the head that would turn least (head 1 at 120 deg)
    assert seq.step(10.0, 0.0, _reading()) is None
    assert seq.phase is Phase.WAIT_BALL and seq.head == 1
    assert seq.heading == pytest.approx(-math.pi / 6)
    # the ball arrives at head 0: that head it is, though it needs 90 deg
    assert seq.step(10.1, 0.0, _reading(0, charged=(False, True, True))) is None
    assert seq.phase is Phase.WAIT_AIM and seq.head == 0
    assert seq.heading == pytest.approx(math.pi / 2) and seq.turn == pytest.approx(math.pi / 2)
    # turned to within the tolerance, but head 0 is not charged
    assert seq.step(10.5, math.pi / 2 - 0.04, _reading(0, charged=(False, True, True))) is None
    assert seq.phase is Phase.WAIT_CHARGE
    # aim lost again
    assert seq.step(10.6, math.pi / 2 - 0.2, _reading(0, charged=(True, True, True))) is None
    assert seq.phase is Phase.WAIT_AIM
    # the ball rolls away: back to waiting for it
    assert seq.step(10.7, math.pi / 2, _reading(None)) is None
    assert seq.phase is Phase.WAIT_BALL
    # held at head 0, aimed and charged: fire, once
    fire = seq.step(11.0, math.pi / 2 + 0.01, _reading(0, kicks=3, held=True))
    assert fire == FireCommand(head=0, power=0.6, request_id=7)
    assert seq.phase is Phase.FIRE
    assert seq.step(11.05, math.pi / 2, _reading(0, kicks=3, held=True)) is None
    # the kicker counts the kick: done
    assert seq.step(11.1, math.pi / 2, _reading(None, charged=(False, True, True), kicks=4)) \
        is None
    assert seq.phase is Phase.DONE and seq.finished
    assert seq.step(11.2, math.pi / 2, _reading(0)) is None  # nothing after the end


def test_the_sequence_fails_on_timeouts() -> None:
    seq = KickSequence(Request(request_id=1, direction=0.0, power=1.0), CFG, start=0.0)
    seq.step(4.9, 0.0, _reading())
    assert seq.phase is Phase.WAIT_BALL
    seq.step(5.1, 0.0, _reading())
    assert seq.phase is Phase.FAILED and "ball" in seq.reason
    # fired but never counted
    seq = KickSequence(Request(request_id=2, direction=0.0, power=1.0), CFG, start=0.0)
    assert seq.step(0.0, 0.0, _reading(0)) is not None
    seq.step(0.4, 0.0, _reading(0))
    assert seq.phase is Phase.FIRE
    seq.step(0.6, 0.0, _reading(0))
    assert seq.phase is Phase.FAILED and "not confirmed" in seq.reason
    # no pose, ever: waits for the aim, never fires
    seq = KickSequence(Request(request_id=3, direction=0.0, power=1.0), CFG, start=0.0)
    assert seq.step(0.1, None, _reading(0)) is None
    assert seq.phase is Phase.WAIT_AIM and seq.head == 0 and seq.turn is None
    seq.step(6.0, None, _reading(0))
    assert seq.phase is Phase.FAILED and "aim" in seq.reason


def test_a_pass_needs_the_tighter_aim() -> None:
    for mode, fires in ((Mode.KICK, True), (Mode.PASS, False)):
        seq = KickSequence(Request(request_id=4, direction=0.0, power=0.3, mode=mode), CFG, 0.0)
        out = seq.step(0.0, 0.04, _reading(0))  # 0.04 rad off: inside 0.05, outside 0.03
        assert (out is not None) is fires


def test_one_head_kicks_with_head_0_only() -> None:
    one = KickerConfig(heads=1)
    seq = KickSequence(Request(request_id=9, direction=math.pi, power=0.5), one, 0.0)
    assert seq.step(0.0, 0.0, _reading(1)) is None  # the ball at a head it does not have
    assert seq.phase is Phase.WAIT_BALL and seq.head == 0
    assert abs(seq.turn or 0.0) == pytest.approx(math.pi)
    assert seq.step(0.1, math.pi, _reading(0)) == FireCommand(0, 0.5, 9)


def test_the_handler_goes_on_at_the_head_facing_a_near_ball() -> None:
    assert handler_head(None, _reading(2, held=True), None, CFG) == 2
    assert handler_head(None, _reading(1), None, CFG) == 1
    assert handler_head((0.5, 0.0), _reading(), None, CFG) == 0
    at120 = (0.4 * math.cos(2.1), 0.4 * math.sin(2.1))
    assert handler_head(at120, _reading(), None, CFG) == 1
    assert handler_head((0.7, 0.0), _reading(), None, CFG) is None  # beyond near
    assert handler_head((0.7, 0.0), _reading(), 0, CFG) == 0  # kept on up to far
    assert handler_head((0.9, 0.0), _reading(), 0, CFG) is None
    assert handler_head(None, _reading(), 0, CFG) is None
    one = KickerConfig(heads=1)
    assert handler_head((-0.4, 0.0), _reading(), None, one) is None  # behind a one-head robot
    assert handler_head(None, _reading(2), None, one) is None
    with pytest.raises(ValueError, match="invalid"):
        handler_head((math.nan, 0.0), None, None, CFG)


# --- against the simulated kicker ---------------------------------------------------------------


def test_the_sequence_and_handler_drive_the_simulated_kicker() -> None:
    """Head indices, angles and power mean the same here as in sim_bridge (no DDS)."""
    from omni_runtime.field import FieldGeometry
    from sim_bridge.kicker import KickerParams
    from sim_bridge.world import RobotSpec, World

    field = FieldGeometry()
    theta0 = 0.4
    with World(field, [RobotSpec("cyan", "r1", (0.0, 0.0, theta0))],
               ball=(-field.half_length, -field.half_width)) as w:
        a = theta0 + head_angles(3)[1]
        hold = 0.25 + field.ball_radius + KickerParams().hold_gap
        w.place_ball(hold * math.cos(a), hold * math.sin(a))  # at head 1
        direction = a + 0.02  # head 1 already aimed within the tolerance
        seq = KickSequence(Request(request_id=3, direction=direction, power=0.5), CFG, w.time)
        fired: FireCommand | None = None
        current: int | None = None
        for _ in range(50):
            s = w.kicker_state("cyan/r1")
            reading = KickerReading(
                heads=tuple(HeadReading(h.charged, h.ball_present, h.handler_on)  # type: ignore[arg-type]
                            for h in s.heads),
                ball_head=None if s.ball_head == 255 else s.ball_head, kicks=s.kicks)
            x, y, th, *_ = w.robot_state("cyan/r1")
            bx, by = w.ball_state()[:2]
            c, sn = math.cos(th), math.sin(th)
            body = (c * (bx - x) + sn * (by - y), -sn * (bx - x) + c * (by - y))
            current = handler_head(body, reading, current, CFG)
            for i in range(3):
                w.set_handler("cyan/r1", i, i == current)
            out = seq.step(w.time, th, reading)
            if out is not None:
                fired = out
                assert w.kick("cyan/r1", out.head, out.power)
            if seq.finished:
                break
            w.step(0.02)
        assert seq.phase is Phase.DONE and fired is not None and fired.head == 1
        w.step(0.02)
        vx, vy = w.ball_state()[3:5]
        assert math.hypot(vx, vy) == pytest.approx(0.5 * 8.0, rel=0.1)
        assert abs(wrap_angle(math.atan2(vy, vx) - direction)) < 0.05
