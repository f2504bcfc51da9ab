"""Tests of the pybullet world (sim_bridge.world) and the kicker logic (sim_bridge.kicker).

Robots are checked against the eq. 15 model (omni_kinematics.dynamics) and eq. 22's closed form;
the passive encoders against omni_kinematics.odometry.PassiveOdometry.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams
from omni_kinematics.odometry import PassiveOdometry
from omni_runtime.field import FieldGeometry
from sim_bridge.kicker import (
    HEAD_ANGLES,
    NO_HEAD,
    Kicker,
    KickerParams,
    check_power,
    zone_head,
)
from sim_bridge.world import RobotSpec, SimParams, World, default_robots

FIELD = FieldGeometry()
P = RobotParams()
R1 = "cyan/r1"
# Ball centre distance from the robot centre where a held ball sits (robot + ball + hold gap).
HOLD = 0.25 + FIELD.ball_radius + KickerParams().hold_gap
CORNER = (-FIELD.half_length, -FIELD.half_width)


def one_robot(pose: tuple[float, float, float] = (0.0, 0.0, 0.0), **params: Any) -> World:
    """One cyan robot; the ball starts in a corner, out of the way."""
    return World(FIELD, [RobotSpec("cyan", "r1", pose, P)], params=SimParams(**params),
                 ball=CORNER)


@pytest.fixture
def world() -> Iterator[World]:
    with one_robot() as w:
        yield w


def run_model(pose: tuple[float, float, float], u: tuple[float, float, float],
              t: float) -> np.ndarray:
    model = OmniDynamics(P, *pose)
    model.step(u, t)
    return model.state


def place_at_head(w: World, name: str, head: int, extra: float = 0.0) -> None:
    x, y, th, *_ = w.robot_state(name)
    a = th + HEAD_ANGLES[head]
    w.place_ball(x + (HOLD + extra) * math.cos(a), y + (HOLD + extra) * math.sin(a))


# --- motors and dynamics ----------------------------------------------------------------------


@pytest.mark.parametrize("theta", [0.0, 0.7])
def test_eq19_voltages_move_the_robot_like_the_eq15_model(theta: float) -> None:
    u = (0.0, 10.0, -10.0)  # eq. 19: wheel 1 off, wheels 2 and 3 opposite
    pose = (-2.0, 1.0, theta)
    with one_robot(pose) as w:
        w.set_voltages(R1, u)
        for _ in range(150):
            w.step(0.01)
            assert w.slipping(R1) == (False, False, False)
        x, y, th, vx, vy, om = w.robot_state(R1)
    ref = run_model(pose, u, 1.5)
    travelled = math.hypot(ref[0] - pose[0], ref[1] - pose[1])
    assert travelled > 0.5
    assert math.hypot(x - ref[0], y - ref[1]) < 0.05 * travelled
    assert math.hypot(vx - ref[3], vy - ref[4]) < 0.05 * math.hypot(ref[3], ref[4])
    assert abs(th - theta) < 1e-6 and abs(om) < 1e-6  # eq. 19 does not turn


def test_equal_voltages_rotate_like_eq22() -> None:
    u = 4.0
    t = 1.0
    with one_robot((1.0, -1.0, 0.0)) as w:
        w.set_voltages(R1, (u, u, u))
        w.step(t)
        x, y, th, _, _, om = w.robot_state(R1)
    # J th'' + 3 beta L^2 th' = 3 alpha L U (eq. 22 with the factor alpha of eq. 15)
    tau = P.J / (3.0 * P.beta * P.L ** 2)
    w_inf = P.alpha * u / (P.beta * P.L)
    expected = w_inf * (t - tau * (1.0 - math.exp(-t / tau)))
    assert 1.0 < expected < math.pi
    assert th == pytest.approx(expected, rel=0.05)
    assert om == pytest.approx(w_inf * (1.0 - math.exp(-t / tau)), rel=0.05)
    assert math.hypot(x - 1.0, y + 1.0) < 1e-6


def test_voltage_step_too_large_slips_caps_the_force_and_lags_the_model() -> None:
    mu = 0.3
    u = (0.0, 24.0, -24.0)
    cap = mu * P.m * 9.81 / 3.0
    assert P.alpha * 24.0 > 2.0 * cap  # the motor wants more than twice what the carpet gives
    with one_robot(mu=mu) as w:
        w.set_voltages(R1, u)
        w.step(w.physics_dt)
        assert w.slipping(R1) == (False, True, True)
        f = w.wheel_forces(R1)
        assert f[1] == pytest.approx(cap) and f[2] == pytest.approx(-cap)
        w.step(1.0 - w.physics_dt)
        x = w.robot_state(R1)[0]
    ref = run_model((0.0, 0.0, 0.0), u, 1.0)
    assert abs(x) < 0.8 * abs(ref[0])  # lags: it had at most mu N per wheel
    # At most mu N per wheel (sqrt(3) cap along -x): x <= a t^2 / 2, plus the half step that
    # semi-implicit Euler gains.
    assert abs(x) <= 0.5 * math.sqrt(3.0) * cap / P.m * 1.0 ** 2 * 1.005


def test_default_friction_slips_only_above_the_limit() -> None:
    cap = 0.8 * P.m * 9.81 / 3.0
    below = 0.95 * cap / P.alpha
    with one_robot() as w:
        w.set_voltages(R1, (below, below, -below))
        w.step(w.physics_dt)
        assert w.slipping(R1) == (False, False, False)
        w.set_voltages(R1, (24.0, 0.0, 0.0))
        w.step(w.physics_dt)
        assert w.slipping(R1)[0]


def test_voltages_are_clipped_to_u_max() -> None:
    with one_robot() as a, one_robot() as b:
        a.set_voltages(R1, (100.0, -1e9, 3.0))
        b.set_voltages(R1, (P.u_max, -P.u_max, 3.0))
        a.step(0.2)
        b.step(0.2)
        assert a.robot_state(R1) == b.robot_state(R1)


def test_robots_collide_and_push_each_other() -> None:
    specs = [RobotSpec("cyan", "r1", (0.0, 0.0, 0.0)), RobotSpec("magenta", "r1", (1.0, 0.0, 0.0))]
    with World(FIELD, specs, ball=CORNER) as w:
        w.set_voltages(R1, (0.0, -12.0, 12.0))  # +x towards magenta/r1
        w.step(2.0)
        x1 = w.robot_state(R1)[0]
        x2 = w.robot_state("magenta/r1")[0]
        assert x2 - x1 >= 0.5 - 0.01  # never closer than two radii
        assert x2 > 1.05  # pushed


def test_robot_stays_inside_the_boundary() -> None:
    with one_robot((5.5, 0.0, 0.0)) as w:
        w.set_voltages(R1, (0.0, -24.0, 24.0))  # full speed towards +x
        w.step(3.0)
        x = w.robot_state(R1)[0]
        assert x <= FIELD.half_length + FIELD.margin - 0.25 + 0.01


# --- passive encoders -------------------------------------------------------------------------


def drive_path(w: World, odo: PassiveOdometry, seconds: float,
               u: tuple[float, float, float]) -> float:
    """Drive with ``u``; feed the encoders to ``odo`` at 100 Hz; worst position error."""
    worst = 0.0
    w.set_voltages(R1, u)
    for _ in range(round(seconds / 0.01)):
        w.step(0.01)
        ox, oy, _ = odo.update(w.encoder_angles(R1))
        x, y, *_ = w.robot_state(R1)
        worst = max(worst, math.hypot(ox - x, oy - y))
    return worst


def test_encoders_integrate_back_to_the_true_path_through_passive_odometry() -> None:
    pose = (-3.0, -2.0, 0.3)
    with one_robot(pose, slip_noise=0.0) as w:
        odo = PassiveOdometry(P, *pose)
        odo.update(w.encoder_angles(R1))
        worst = 0.0
        for u in [(0.0, 10.0, -10.0), (6.0, 9.0, -3.0), (-8.0, 2.0, 9.0), (3.0, 3.0, 3.0)]:
            worst = max(worst, drive_path(w, odo, 1.5, u))
        th = w.robot_state(R1)[2]
        assert odo.distance > 3.0  # a few metres
        assert worst < 0.03
        assert abs(math.remainder(odo.theta - th, 2.0 * math.pi)) < 0.02
        q = 2.0 * math.pi / SimParams().encoder_counts
        angles = w.encoder_angles(R1)
        assert max(abs(a) for a in angles) > 100 * q
        for a in angles:
            assert abs(a / q - round(a / q)) < 1e-6  # whole counts


def test_encoder_resolution_is_visible() -> None:
    counts = 64
    with one_robot(slip_noise=0.0, encoder_counts=counts) as w:
        w.set_voltages(R1, (0.0, 2.0, -2.0))
        seen = set()
        for _ in range(100):
            w.step(w.physics_dt)
            seen.add(w.encoder_angles(R1)[0])  # passive wheel 1 rolls along x; wheel 2 does not
        q = 2.0 * math.pi / counts
        diffs = np.diff(sorted(seen))
        assert len(seen) > 2
        assert np.allclose(diffs, q)  # values step by one count at a time, nothing in between


def test_drive_wheel_slip_does_not_reach_the_passive_encoders() -> None:
    pose = (0.0, 0.0, 0.0)
    with one_robot(pose, slip_noise=0.0, mu=0.3) as w:
        odo = PassiveOdometry(P, *pose)
        odo.update(w.encoder_angles(R1))
        worst = drive_path(w, odo, 1.0, (0.0, 24.0, -24.0))
        assert w.slipping(R1)[1] or abs(w.wheel_forces(R1)[1]) > 0.0
        assert worst < 0.01


def test_slip_noise_grows_with_acceleration_and_is_seeded() -> None:
    def encoder_error(seed: int, noise: float, u: float) -> float:
        pose = (0.0, 0.0, 0.0)
        with World(FIELD, [RobotSpec("cyan", "r1", pose)], ball=CORNER,
                   params=SimParams(slip_noise=noise, encoder_counts=1 << 20), seed=seed) as w:
            odo = PassiveOdometry(P, *pose)
            odo.update(w.encoder_angles(R1))
            err = 0.0
            for k in range(200):
                # alternating voltage steps: large accelerations
                sign = 1.0 if (k // 10) % 2 == 0 else -1.0
                err = max(err, drive_path(w, odo, 0.01, (0.0, sign * u, -sign * u)))
            return err

    quiet = encoder_error(1, 0.0, 10.0)
    noisy = encoder_error(1, 0.01, 10.0)
    assert quiet < 1e-3 < noisy
    assert encoder_error(1, 0.01, 10.0) == noisy
    assert encoder_error(2, 0.01, 10.0) != noisy


# --- determinism ------------------------------------------------------------------------------


def scripted_run(seed: int, noise: float = 0.001) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(7)
    out: list[tuple[float, ...]] = []
    with World(FIELD, default_robots(FIELD), params=SimParams(slip_noise=noise), seed=seed) as w:
        w.place_ball(-1.0, 0.2, vx=-1.0)
        w.set_handler("cyan/r4", 0, True)
        for tick in range(200):  # 2 s at 100 Hz
            for name in w.robot_names:
                if tick % 10 == 0:
                    w.set_voltages(name, tuple(rng.uniform(-15.0, 15.0, 3)))
            if tick == 100:
                w.kick("cyan/r4", 0, 0.8)
            w.step(0.01)
        for name in w.robot_names:
            out.append(w.robot_state(name) + w.encoder_angles(name))
        out.append(w.ball_state())
    return out


def test_same_seed_and_commands_give_bit_identical_states() -> None:
    first = scripted_run(3)
    assert scripted_run(3) == first
    other = scripted_run(4)
    assert other != first
    # only the encoders (slip noise) depend on the seed; the physics does not
    assert [s[:6] for s in other] == [s[:6] for s in first]


def test_two_worlds_coexist_and_do_not_disturb_each_other() -> None:
    with one_robot() as a, one_robot() as b, one_robot() as c:
        assert len({a.client_id, b.client_id, c.client_id}) == 3
        a.set_voltages(R1, (0.0, 5.0, -5.0))
        c.set_voltages(R1, (0.0, 5.0, -5.0))
        for _ in range(50):
            a.step(0.01)
            b.step(0.01)  # interleaved with a, b idles
        c.step(0.5)
        assert a.robot_state(R1) == c.robot_state(R1)
        assert b.robot_state(R1)[:3] == (0.0, 0.0, 0.0)


# --- ball, field and last touch --------------------------------------------------------------


def test_ball_bounces_off_the_boundary_and_rolls_to_a_stop() -> None:
    with World(FIELD, []) as w:
        w.place_ball(5.0, 2.5, vx=4.0)  # beside the blue goal, towards the +x boundary
        wall = FIELD.half_length + FIELD.margin
        max_x, min_vx = 0.0, 0.0
        for _ in range(1500):
            w.step(0.01)
            x, *_, vx, _, _ = w.ball_state()
            max_x, min_vx = max(max_x, x), min(min_vx, vx)
        assert wall - FIELD.ball_radius - 0.02 < max_x <= wall - FIELD.ball_radius + 0.01
        assert min_vx < -0.3  # came back
        x, _, z, vx, vy, _ = w.ball_state()
        assert math.hypot(vx, vy) < 0.01  # rolling friction stopped it
        assert x < wall - FIELD.ball_radius - 0.1
        assert z == pytest.approx(FIELD.ball_radius, abs=2e-3)


def test_rolling_ball_decelerates_at_the_set_rate() -> None:
    decel = 0.5
    with World(FIELD, [], params=SimParams(ball_rolling_decel=decel)) as w:
        w.place_ball(-3.0, 0.0, vx=3.0)
        w.step(2.0)
        v = w.ball_state()[3]
        assert v == pytest.approx(3.0 - 2.0 * decel, rel=0.05)


def test_ball_shot_at_the_goal_stays_in_the_net() -> None:
    with World(FIELD, []) as w:
        w.place_ball(4.0, 0.3, vx=6.0)
        w.step(4.0)
        x, y, *_ = w.ball_state()
        assert FIELD.half_length < x < FIELD.half_length + FIELD.goal_depth
        assert abs(y) < FIELD.goal_width / 2.0


def test_goal_post_deflects_the_ball() -> None:
    (px, py), _ = FIELD.goal_posts("yellow")
    with World(FIELD, []) as w:
        w.place_ball(px + 2.0, py, vx=-3.0)  # straight at the post
        w.step(1.5)
        assert w.ball_state()[3] > 0.0  # bounced back


def test_last_touch_is_the_robot_that_pushed_the_ball(world: World) -> None:
    world.place_ball(0.6, 0.0)
    assert world.last_touch() is None
    world.set_voltages(R1, (0.0, -6.0, 6.0))  # +x, into the ball
    world.step(1.0)
    assert world.last_touch() == ("cyan", "r1")
    assert world.last_touch_time is not None and 0.0 < world.last_touch_time <= 1.0
    assert world.ball_state()[3] > 0.3  # pushed along +x
    world.place_ball(-2.0, 2.0)
    assert world.last_touch() is None


def test_last_touch_follows_the_most_recent_robot() -> None:
    specs = [RobotSpec("cyan", "r1", (-1.0, 0.0, 0.0)),
             RobotSpec("magenta", "r2", (1.5, 0.0, math.pi))]
    with World(FIELD, specs, ball=CORNER) as w:
        w.place_ball(-0.5, 0.0, vx=0.0)
        w.set_voltages(R1, (0.0, -8.0, 8.0))
        w.step(0.5)
        assert w.last_touch() == ("cyan", "r1")
        w.set_voltages(R1, (12.0, -6.0, -6.0))  # sideways (+y), out of the ball's way
        w.set_voltages("magenta/r2", (0.0, -8.0, 8.0))  # field -x: at the ball
        w.step(3.0)
        assert w.last_touch() == ("magenta", "r2")
        assert w.ball_state()[3] < -0.3  # magenta/r2 pushed it back along -x


# --- kicker and ball handler ------------------------------------------------------------------


def test_ball_at_head_1_is_held_while_moving_slowly_and_lost_when_turning_fast(
        world: World) -> None:
    place_at_head(world, R1, 1, extra=0.01)
    world.set_handler(R1, 1, True)
    world.step(0.02)
    state = world.kicker_state(R1)
    assert state.ball_head == 1 and state.heads[1].ball_present and state.heads[1].handler_on
    world.set_voltages(R1, (0.0, 3.0, -3.0))  # slow, along -x
    for _ in range(100):
        world.step(0.02)
        x, y, th, vx, vy, _ = world.robot_state(R1)
        bx, by, *_ = world.ball_state()
        a = th + HEAD_ANGLES[1]
        assert math.hypot(bx - x - HOLD * math.cos(a), by - y - HOLD * math.sin(a)) < 0.02
        assert world.kicker_state(R1).ball_head == 1
    assert x < -0.5 and math.hypot(vx, vy) < KickerParams().v_dribble_max  # it went somewhere
    world.set_voltages(R1, (20.0, 20.0, 20.0))  # spin up beyond omega_dribble_max
    lost_at = None
    for k in range(100):
        world.step(0.01)
        if world.kicker_state(R1).ball_head == NO_HEAD:
            lost_at = k
            break
    assert lost_at is not None
    assert abs(world.robot_state(R1)[5]) > KickerParams().omega_dribble_max
    world.step(0.5)
    x, y, *_ = world.robot_state(R1)
    bx, by, *_ = world.ball_state()
    assert math.hypot(bx - x, by - y) > HOLD + 0.2  # it flew off


def test_ball_is_not_captured_with_the_handler_off_or_at_another_head(world: World) -> None:
    place_at_head(world, R1, 1, extra=0.01)
    world.set_handler(R1, 0, True)
    world.step(0.1)
    state = world.kicker_state(R1)
    assert state.ball_head == NO_HEAD and state.heads[1].ball_present
    assert not state.heads[0].ball_present


def test_handler_off_releases_the_ball(world: World) -> None:
    place_at_head(world, R1, 2)
    world.set_handler(R1, 2, True)
    world.step(0.02)
    assert world.kicker_state(R1).ball_head == 2
    world.set_handler(R1, 2, False)
    world.step(0.02)
    assert world.kicker_state(R1).ball_head == NO_HEAD


@pytest.mark.parametrize(("head", "power"), [(0, 0.5), (1, 1.0), (2, 0.25)])
def test_kick_sends_the_ball_along_the_head_at_the_mapped_speed(
        world: World, head: int, power: float) -> None:
    world.place_robot(R1, 0.0, 0.0, 0.4)
    place_at_head(world, R1, head)
    world.set_handler(R1, head, True)
    world.step(0.02)
    assert world.kicker_state(R1).ball_head == head
    assert world.kick(R1, head, power)
    world.step(0.02)
    _, _, _, vx, vy, _ = world.ball_state()
    speed = power * KickerParams().kick_speed_max
    assert math.hypot(vx, vy) == pytest.approx(speed, rel=0.1)
    a = 0.4 + HEAD_ANGLES[head]
    assert (vx * math.cos(a) + vy * math.sin(a)) / math.hypot(vx, vy) > math.cos(0.05)
    state = world.kicker_state(R1)
    assert state.kicks == 1 and state.ball_head == NO_HEAD
    assert not state.heads[head].charged and state.heads[head].charge < 0.05
    assert world.last_touch() == ("cyan", "r1")


def test_head_is_uncharged_until_the_recharge_time(world: World) -> None:
    recharge = KickerParams().recharge_time
    place_at_head(world, R1, 0)
    assert world.kick(R1, 0, 0.3)
    world.place_ball(-2.0, -2.0)
    world.step(1.0)
    state = world.kicker_state(R1)
    assert not state.heads[0].charged
    assert state.heads[0].charge == pytest.approx(1.0 / recharge, abs=0.01)
    assert state.heads[1].charged and state.heads[2].charged  # other heads are independent
    place_at_head(world, R1, 0)
    assert not world.kick(R1, 0, 1.0)  # refused: the ball stays
    world.step(0.02)
    assert math.hypot(*world.ball_state()[3:5]) < 0.05
    world.step(recharge - 1.0 - 0.02 - 0.02)
    assert not world.kicker_state(R1).heads[0].charged
    world.step(0.02)  # now recharge_time after the kick
    assert world.kicker_state(R1).heads[0].charged
    assert world.kick(R1, 0, 1.0)
    world.step(0.02)
    assert math.hypot(*world.ball_state()[3:5]) > 7.0


def test_kick_without_a_ball_discharges_the_head(world: World) -> None:
    world.place_ball(3.0, 3.0)
    assert world.kick(R1, 2, 1.0)
    world.step(0.1)
    assert math.hypot(*world.ball_state()[3:5]) < 1e-3
    assert world.kicker_state(R1).kicks == 1
    assert not world.kicker_state(R1).heads[2].charged


def test_opponent_touching_a_held_ball_knocks_it_free() -> None:
    specs = [RobotSpec("cyan", "r1", (0.0, 0.0, 0.0)),
             RobotSpec("magenta", "r1", (1.5, 0.0, math.pi))]
    with World(FIELD, specs, ball=CORNER) as w:
        place_at_head(w, R1, 0)
        w.set_handler(R1, 0, True)
        w.step(0.02)
        assert w.kicker_state(R1).ball_head == 0
        w.set_voltages("magenta/r1", (0.0, -8.0, 8.0))  # its +x is -x of the field: at the ball
        for _ in range(150):
            w.step(0.01)
            if w.kicker_state(R1).ball_head == NO_HEAD:
                break
        assert w.kicker_state(R1).ball_head == NO_HEAD
        assert w.last_touch() == ("magenta", "r1")
        assert w.time > 0.5  # it took magenta/r1 the drive to the ball


def test_kicker_state_matches_the_message_fields(world: World) -> None:
    state = world.kicker_state(R1)
    assert {f for f in vars(state)} == {"heads", "ball_head", "kicks", "last_request_id"}
    assert {f for f in vars(state.heads[0])} == {"angle", "charged", "charge", "ball_present",
                                                 "handler_on"}
    assert [h.angle for h in state.heads] == pytest.approx([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    assert state.ball_head == NO_HEAD and state.kicks == 0 and state.last_request_id == 0


def test_kicker_logic_charges_linearly_and_refuses_uncharged_kicks() -> None:
    k = Kicker(KickerParams(recharge_time=2.0, kick_speed_max=8.0))
    assert k.charged(0, 0.0) and k.fire(0, 0.5, 0.0) == pytest.approx(4.0)
    assert k.charge(0, 0.5) == pytest.approx(0.25)
    assert k.fire(0, 1.0, 1.9) is None and k.kicks == 1
    assert k.charged(0, 2.0) and k.fire(0, 1.0, 2.0) == pytest.approx(8.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_capture_zones_do_not_overlap_and_lie_in_front_of_their_head(dx: float, dy: float) -> None:
    head = zone_head(dx, dy, 0.34, 0.42, 0.08)
    hits = [zone_head(dx, dy, 0.34, 0.42, 0.08) == i for i in range(3)]
    assert sum(hits) <= 1
    if head is not None:
        a = HEAD_ANGLES[head]
        assert 0.34 <= dx * math.cos(a) + dy * math.sin(a) <= 0.42


# --- refused input ----------------------------------------------------------------------------


def test_bad_input_is_refused_naming_what_was_wrong(world: World) -> None:
    with pytest.raises(ValueError, match=r"cyan/r1.*voltages.*finite"):
        world.set_voltages(R1, (0.0, math.nan, 1.0))
    with pytest.raises(ValueError, match=r"voltages"):
        world.set_voltages(R1, (1.0, 2.0))
    with pytest.raises(ValueError, match=r"unknown robot 'cyan/r9'.*cyan/r1"):
        world.set_voltages("cyan/r9", (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"unknown robot 'nobody'"):
        world.robot_state("nobody")
    with pytest.raises(ValueError, match=r"power 1\.5.*\[0, 1\]"):
        world.kick(R1, 0, 1.5)
    with pytest.raises(ValueError, match=r"power nan"):
        world.kick(R1, 0, math.nan)
    with pytest.raises(ValueError, match=r"head 3"):
        world.set_handler(R1, 3, True)
    with pytest.raises(ValueError, match=r"multiple of the physics step"):
        world.step(0.0031)
    with pytest.raises(ValueError, match=r"dt"):
        world.step(-0.01)
    with pytest.raises(ValueError, match=r"outside the boundary"):
        world.place_ball(20.0, 0.0)
    with pytest.raises(ValueError, match=r"place_robot.*finite"):
        world.place_robot(R1, math.inf, 0.0, 0.0)
    assert world.robot_state(R1)[:3] == (0.0, 0.0, 0.0)  # nothing was applied


def test_bad_configuration_is_refused() -> None:
    with pytest.raises(ValueError, match=r"robot_radius.*0.2 m\^2"):
        SimParams(robot_radius=0.3)
    with pytest.raises(ValueError, match=r"physics_rate.*500"):
        SimParams(physics_rate=200.0)
    with pytest.raises(ValueError, match=r"unknown keys \['rate'\]"):
        SimParams.from_mapping({"rate": 1000})
    with pytest.raises(ValueError, match=r"team"):
        RobotSpec("red", "r1")
    with pytest.raises(ValueError, match=r"not unique"):
        World(FIELD, [RobotSpec("cyan", "r1"), RobotSpec("cyan", "r1", (2.0, 0.0, 0.0))],
              ball=CORNER)
    with pytest.raises(ValueError, match=r"overlap"):
        World(FIELD, [RobotSpec("cyan", "r1"), RobotSpec("cyan", "r2", (0.3, 0.0, 0.0))],
              ball=CORNER)
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        check_power(-0.1)


def test_default_line_up_and_lifetime() -> None:
    specs = default_robots(FIELD)
    assert [s.key for s in specs] == [f"{t}/r{i}" for t in ("cyan", "magenta")
                                      for i in range(1, 5)]
    w = World(FIELD, specs, params=SimParams(physics_rate=1000.0))
    assert w.physics_dt == pytest.approx(0.001)
    w.step(0.01)
    assert w.time == pytest.approx(0.01)
    assert set(w.static_bodies) >= {"carpet", "goal_yellow_post_left", "goal_blue_crossbar",
                                    "flag_front_left", "boundary_blue"}
    w.close()
    w.close()  # idempotent
    with pytest.raises(ValueError, match=r"closed"):
        w.step(0.01)
