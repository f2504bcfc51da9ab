"""Core tests of omni_control: PID/PD (eq. 18, 26, 28-29), mixing (eq. 27, 30), goals, status."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omni_control.controller import ControlGains, ControlOutput, OmniController, Status
from omni_control.goals import (
    Frame,
    Goal,
    Heading,
    Limits,
    LineGoal,
    PathGoal,
    PointGoal,
    Pose,
    TrajectoryGoal,
    VelocityGoal,
    sinusoid,
    trapezoid,
    trapezoid_duration,
)
from omni_control.pid import PID, HeadingPD
from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams, drive_directions

S60, C60 = math.sin(math.pi / 3), math.cos(math.pi / 3)
PARAMS = RobotParams()


def _bare(**kw: float) -> ControlGains:
    """Gains with every term off except those given."""
    base = dict(kp_xy=0.0, ki_xy=0.0, kd_xy=0.0, kp_theta=0.0, kd_theta=0.0, feedforward=0.0)
    base.update(kw)
    return ControlGains(**base)


def _hold_at(x: float, y: float, heading: Heading) -> LineGoal:
    """A goal whose position reference stays at (x, y)."""
    return LineGoal(start=(x, y), end=(x, y), heading=heading)


# --- PID (eq. 18, 26) -------------------------------------------------------------------------


def test_pid_steps_by_hand() -> None:
    pid = PID(2.0, 0.5, 1.0, tau=0.1)
    # First step: nothing to integrate or differentiate yet.
    assert pid.step(1.0, 0.0, 0.1) == pytest.approx(2.0)
    # e = 0.8; rate = (0.1 * 0 + 0.2) / 0.2 = 1; I = 0.5 * 0.8 * 0.1 = 0.04.
    assert pid.step(1.0, 0.2, 0.1) == pytest.approx(1.6 + 0.04 - 1.0)
    # e = 0.7; rate = (0.1 * 1 + 0.1) / 0.2 = 1; I = 0.04 + 0.035.
    assert pid.step(1.0, 0.3, 0.1) == pytest.approx(1.4 + 0.075 - 1.0)
    assert pid.integral == pytest.approx(0.075)


def test_derivative_filter_is_first_order_on_measurement() -> None:
    pid = PID(0.0, 0.0, 1.0, tau=0.1)
    pid.step(0.0, 0.0, 0.1)
    rates = []
    for _ in range(4):
        pid.step(0.0, 1.0, 0.1)  # measurement steps 0 -> 1, then stays
        rates.append(pid.rate)
    # d_k = (tau d_{k-1} + dy) / (tau + dt): 5, then halving each step.
    assert rates == pytest.approx([5.0, 2.5, 1.25, 0.625])
    # A step of the reference gives no derivative kick (D acts on the measurement).
    pid = PID(1.0, 0.0, 10.0, tau=0.02)
    pid.step(0.0, 0.0, 0.01)
    assert pid.step(1.0, 0.0, 0.01) == pytest.approx(1.0)
    # With the reference's own rate the D term is K_D (ref_rate - y_dot_f).
    assert pid.step(1.0, 0.0, 0.01, ref_rate=0.5) == pytest.approx(1.0 + 10.0 * 0.5)


def test_anti_windup_bounds_integral_under_sustained_saturation() -> None:
    pid = PID(1.0, 10.0, 0.0, limit=5.0)
    for _ in range(1000):  # 10 s at e = 10: a free integral would reach 1000
        assert pid.step(10.0, 0.0, 0.01) == 5.0
    assert abs(pid.integral) <= 5.0
    # The error reverses: the output leaves saturation at once (no wound-up integral to unwind).
    assert pid.step(-10.0, 0.0, 0.01) < 0.0
    # Saturation signalled downstream freezes the integral too, but only while it pushes outwards.
    pid = PID(1.0, 1.0, 0.0)
    pid.step(1.0, 0.0, 0.1)
    for _ in range(100):
        pid.step(1.0, 0.0, 0.1, saturated=True)
    assert pid.integral == 0.0
    pid = PID(0.1, 1.0, 0.0)
    for _ in range(6):
        pid.step(1.0, 0.0, 0.1)  # I = 0.5
    # Error reversed while the output (-0.1 + 0.4 > 0) is still saturated: I may shrink.
    pid.step(-1.0, 0.0, 0.1, saturated=True)
    assert pid.integral == pytest.approx(0.4)


def test_integral_clamped_to_i_limit() -> None:
    pid = PID(0.0, 1.0, 0.0, i_limit=2.0)
    for _ in range(100):
        pid.step(1.0, 0.0, 0.1)
    assert pid.integral == 2.0


def test_heading_error_wraps() -> None:
    pd = HeadingPD(1.0, 0.0)
    # From 179 deg to -179 deg is +2 deg, not -358 deg.
    assert pd.step(math.radians(-179.0), math.radians(179.0), 0.01) == pytest.approx(
        math.radians(2.0))
    # The measured rate across the wrap is +2 deg per step too.
    pd = HeadingPD(0.0, 1.0)
    pd.step(0.0, math.radians(179.0), 0.01)
    pd.step(0.0, math.radians(-179.0), 0.01)
    assert pd.rate == pytest.approx(math.radians(2.0) / 0.01)
    # Output limit: the chapter's +-10 V.
    assert HeadingPD(100.0, 10.0).step(1.0, 0.0, 0.01) == 10.0


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_pid_refuses_bad_gains(bad: float) -> None:
    with pytest.raises(ValueError, match=r"PID\.kd = .* allowed range \[0\.0, inf\)"):
        PID(1.0, 0.0, bad)


# --- controller: mixing and saturation (eq. 27, 30) -------------------------------------------


def test_projection_and_mixing_by_hand() -> None:
    # K_p = 10 V/m on e = (0.1, 0) m gives V = (1, 0) V; heading K_p = 10 V/rad on 0.1 rad: w = 1.
    ctl = OmniController(PARAMS, _bare(kp_xy=10.0, kp_theta=10.0))
    ctl.set_goal(_hold_at(0.1, 0.0, Heading.fixed(math.pi / 2 + 0.1)))
    out = ctl.step((0.0, 0.0, math.pi / 2), 0.0)
    # At theta = 90 deg: R D_1 = (-1, 0), R D_2 = (1/2, -sin 60), R D_3 = (1/2, sin 60),
    # so v = V^T R D_i = (-1, 0.5, 0.5) (eq. 27) and u = v + w (eq. 30).
    assert out.u == pytest.approx((0.0, 1.5, 1.5))
    assert out.status is Status.MOVING


def test_projection_at_zero_heading() -> None:
    ctl = OmniController(PARAMS, _bare(kp_xy=10.0))
    ctl.set_goal(_hold_at(0.1, 0.2, Heading.hold()))
    out = ctl.step((0.0, 0.0, 0.0), 0.0)
    V = (1.0, 2.0)
    expected = (V[1], -S60 * V[0] - C60 * V[1], S60 * V[0] - C60 * V[1])
    assert out.u == pytest.approx(expected)


def test_pure_heading_error_gives_three_equal_voltages() -> None:
    ctl = OmniController(PARAMS, ControlGains.chapter())
    ctl.set_goal(PointGoal(target=(0.0, 0.0), heading=Heading.fixed(0.05)))
    out = ctl.step((0.0, 0.0, 0.0), 0.0)
    assert out.u == pytest.approx((5.0, 5.0, 5.0))  # K_p = 100 V/rad times 0.05 rad
    # A large error is limited to the chapter's 10 V, still equal on all wheels.
    ctl.set_goal(PointGoal(target=(0.0, 0.0), heading=Heading.fixed(-1.0)))
    assert ctl.step((0.0, 0.0, 0.0), 0.01).u == pytest.approx((-10.0, -10.0, -10.0))


def test_saturation_keeps_direction_and_heading_priority() -> None:
    ctl = OmniController(PARAMS, _bare(kp_xy=100.0, kp_theta=100.0))
    ctl.set_goal(_hold_at(1.0, 0.5, Heading.fixed(0.3)))
    th = 0.2
    out = ctl.step((0.0, 0.0, th), 0.0)
    u = np.array(out.u)
    V = np.array([100.0, 50.0])
    v = drive_directions(th) @ V  # unsaturated translational parts, up to 123 V
    w = 10.0  # 100 V/rad * 0.3 rad limited to 10 V: heading keeps all of its share
    scale = (u - w) / v
    assert scale == pytest.approx(np.full(3, scale[0]))  # one factor: ratios unchanged
    assert 0.0 < scale[0] < 1.0
    assert np.abs(u).max() == pytest.approx(PARAMS.u_max)
    force = drive_directions(th).T @ u  # sum u_i R D_i: the w part cancels
    assert force / np.linalg.norm(force) == pytest.approx(V / np.linalg.norm(V))


@pytest.mark.parametrize(("velocity", "rate"), [((0.5, 0.2), 0.0), ((0.0, 0.0), 1.0)])
def test_feedforward_alone_runs_the_plant_at_the_reference_velocity(
        velocity: tuple[float, float], rate: float) -> None:
    # No feedback at all: the model's back-EMF voltages (beta / alpha) v give exactly v.
    ctl = OmniController(PARAMS, _bare(feedforward=1.0))
    goal = VelocityGoal(velocity=velocity, heading=Heading.constant_rate(rate),
                        limits=Limits(a_max=math.inf))
    ctl.set_goal(goal)
    plant = OmniDynamics(PARAMS)
    for k in range(600):
        plant.step(ctl.step((plant.x, plant.y, plant.theta), 0.01 * k).u, 0.01)
    assert (plant.vx, plant.vy, plant.omega) == pytest.approx((*velocity, rate), abs=1e-3)


def test_gains_refused_with_field_value_and_range() -> None:
    with pytest.raises(ValueError, match=r"ControlGains\.ki_xy = -1\.0 .*allowed range \[0\.0"):
        ControlGains(ki_xy=-1.0)
    with pytest.raises(ValueError, match=r"ControlGains\.kp_theta = nan"):
        ControlGains(kp_theta=math.nan)
    with pytest.raises(ValueError, match=r"ControlGains\.tau_xy = inf"):
        ControlGains(tau_xy=math.inf)
    assert ControlGains() == ControlGains.chapter()
    assert (ControlGains().kp_xy, ControlGains().ki_xy, ControlGains().kd_xy) == (1.0, 1.0, 10.0)


# --- controller: faults, never a bad voltage --------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _WildGoal(Goal):
    """A goal whose reference is whatever hypothesis gives, finite or not."""

    values: tuple[float, float, float, float, float]

    def _motion(self, t: float, origin: Pose) -> tuple[float, float, float, float, float, float]:
        x, y, vx, vy, along = self.values
        return x, y, vx, vy, along, 0.0

    def _motion_duration(self, origin: Pose) -> float:
        return 1.0


anything = st.floats(allow_nan=True, allow_infinity=True)
finite = st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def goals(draw: st.DrawFn) -> Goal:
    heading = draw(st.sampled_from([Heading.hold(), Heading.along_path(0.0),
                                    Heading.fixed(draw(finite)), Heading.face(1.0, 2.0),
                                    Heading.constant_rate(draw(st.floats(-1e6, 1e6)))]))
    if draw(st.booleans()):
        return PointGoal(target=(draw(finite), draw(finite)), heading=heading)
    a, b, c, d, e = (draw(anything) for _ in range(5))
    return _WildGoal(values=(a, b, c, d, e), heading=heading)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(goal=goals(), poses=st.lists(st.tuples(anything, anything, anything, anything),
                                     min_size=1, max_size=6),
       tuned=st.booleans())
def test_voltages_always_finite_and_within_u_max(goal: Goal,
                                                 poses: list[tuple[float, ...]],
                                                 tuned: bool) -> None:
    ctl = OmniController(PARAMS, ControlGains.tuned() if tuned else ControlGains.chapter())
    ctl.set_goal(goal)
    for x, y, th, t in poses:
        out = ctl.step((x, y, th), t)
        assert all(math.isfinite(v) and abs(v) <= PARAMS.u_max for v in out.u)
        if not all(math.isfinite(v) for v in (x, y, th, t)):
            assert out.status is Status.FAULT and out.u == (0.0, 0.0, 0.0) and out.fault


def test_non_finite_input_does_not_poison_the_state() -> None:
    def run(bad: bool) -> list[ControlOutput]:
        ctl = OmniController(PARAMS, ControlGains.tuned())
        ctl.set_goal(PointGoal(target=(1.0, 0.0)))
        outs = []
        for k in range(20):
            pose = (0.01 * k, 0.0, 0.0)
            if k == 7:  # a lost measurement; the faulty run gets garbage instead
                if bad:
                    assert ctl.step((math.nan, 0.0, 0.0), 0.01 * k).status is Status.FAULT
                    assert ctl.step(pose, math.inf).status is Status.FAULT
                    assert ctl.step((0.0, -math.inf, 0.0), 0.01 * k).u == (0.0, 0.0, 0.0)
                continue
            outs.append(ctl.step(pose, 0.01 * k))
        return outs

    assert run(bad=True) == run(bad=False)


def test_non_finite_reference_is_a_fault() -> None:
    ctl = OmniController(PARAMS)
    ctl.set_goal(_WildGoal(values=(math.nan, 0.0, 0.0, 0.0, 0.0)))
    out = ctl.step((0.0, 0.0, 0.0), 0.0)
    assert out.status is Status.FAULT and out.u == (0.0, 0.0, 0.0) and "reference" in out.fault


def test_idle_without_goal() -> None:
    ctl = OmniController(PARAMS)
    assert ctl.step((0.0, 0.0, 0.0), 0.0) == ControlOutput((0.0, 0.0, 0.0), Status.IDLE)
    ctl.set_goal(PointGoal(target=(1.0, 0.0)))
    ctl.set_goal(None)
    assert ctl.step((0.0, 0.0, 0.0), 0.1).status is Status.IDLE


# --- closed loop on OmniDynamics --------------------------------------------------------------


def _closed_loop(ctl: OmniController, seconds: float,
                 pinned: bool = False) -> tuple[OmniDynamics, list[ControlOutput]]:
    plant = OmniDynamics(PARAMS)
    outs = []
    for k in range(round(seconds / 0.01)):
        out = ctl.step((plant.x, plant.y, plant.theta), 0.01 * k)
        outs.append(out)
        if not pinned:
            plant.step(out.u, 0.01)
    return plant, outs


def test_closed_loop_reaches_point_goal() -> None:
    goal = PointGoal(target=(1.0, 0.5), heading=Heading.fixed(1.0))
    ctl = OmniController(PARAMS, ControlGains.tuned())
    ctl.set_goal(goal)
    plant, outs = _closed_loop(ctl, 4.0)
    statuses = [o.status for o in outs]
    assert statuses[-1] is Status.REACHED
    assert Status.BLOCKED not in statuses
    first = statuses.index(Status.REACHED) * 0.01
    assert first >= goal.duration((0.0, 0.0, 0.0)) + goal.tolerance.settle_time - 1e-9
    assert math.hypot(plant.x - 1.0, plant.y - 0.5) < goal.tolerance.position
    assert abs(plant.theta - 1.0) < goal.tolerance.heading


def test_chapter_gains_also_converge() -> None:
    ctl = OmniController(PARAMS, ControlGains.chapter())
    ctl.set_goal(PointGoal(target=(1.0, 0.0)))
    plant, outs = _closed_loop(ctl, 4.0)
    assert math.hypot(plant.x - 1.0, plant.y) < 0.1
    assert Status.BLOCKED not in [o.status for o in outs]


def test_blocked_when_pinned() -> None:
    goal = PointGoal(target=(2.0, 0.0))
    ctl = OmniController(PARAMS, ControlGains.tuned())
    ctl.set_goal(goal)
    _, outs = _closed_loop(ctl, 4.0, pinned=True)
    hard = [max(map(abs, o.u)) >= 0.5 * PARAMS.u_max for o in outs]
    blocked = [o.status is Status.BLOCKED for o in outs]
    assert any(blocked)
    t_hard, t_blocked = hard.index(True) * 0.01, blocked.index(True) * 0.01
    assert goal.tolerance.blocked_time - 1e-9 <= t_blocked - t_hard <= 1.5


def test_motor_saturation_freezes_the_position_integral() -> None:
    ctl = OmniController(PARAMS, ControlGains.tuned())
    ctl.set_goal(PointGoal(target=(1.0, 0.0)))
    integrals = []
    for k in range(300):  # pinned for 3 s: the motors saturate within about 0.3 s
        out = ctl.step((0.0, 0.0, 0.0), 0.01 * k)
        if max(map(abs, out.u)) >= PARAMS.u_max - 1e-9:
            integrals.append(ctl.integral)
    assert len(integrals) > 200
    # Conditional integration: no growth while saturated (a free one would clamp at u_max).
    assert integrals[-1] == pytest.approx(integrals[1])
    assert abs(integrals[-1][0]) < 0.1 * PARAMS.u_max


# --- goals ------------------------------------------------------------------------------------


def test_trapezoid_by_hand() -> None:
    # 1 m at 1 m/s, 2 m/s^2: 0.5 s up, 0.5 s cruise, 0.5 s down.
    assert trapezoid_duration(1.0, 1.0, 2.0) == pytest.approx(1.5)
    assert trapezoid(1.0, 1.0, 2.0, 0.5) == pytest.approx((0.25, 1.0))
    assert trapezoid(1.0, 1.0, 2.0, 0.75) == pytest.approx((0.5, 1.0))
    assert trapezoid(1.0, 1.0, 2.0, 1.25) == pytest.approx((1.0 - 0.0625, 0.5))
    # Triangle: 0.25 m at 1 m/s^2 peaks at 0.5 m/s.
    assert trapezoid_duration(0.25, 1.0, 1.0) == pytest.approx(1.0)
    assert trapezoid(0.25, 1.0, 1.0, 0.5) == pytest.approx((0.125, 0.5))
    # Infinite limits: a step.
    assert trapezoid(2.0, math.inf, math.inf, 0.0) == (2.0, 0.0)


def _ends(goal: Goal, origin: Pose) -> tuple[tuple[float, ...], tuple[float, ...]]:
    def tup(t: float) -> tuple[float, ...]:
        r = goal.reference(t, origin)
        return (r.x, r.y, r.vx, r.vy, r.theta, r.omega)

    return tup(0.0), tup(goal.duration(origin))


def test_point_goal_reference() -> None:
    origin = (0.0, 0.0, 0.2)
    goal = PointGoal(target=(3.0, 4.0), limits=Limits(v_max=1.0, a_max=2.0))
    assert goal.duration(origin) == pytest.approx(5.5)
    start, end = _ends(goal, origin)
    assert start == pytest.approx((0.0, 0.0, 0.0, 0.0, 0.2, 0.0))
    assert end == pytest.approx((3.0, 4.0, 0.0, 0.0, 0.2, 0.0))
    mid = goal.reference(2.75, origin)
    assert (mid.x, mid.y, mid.vx, mid.vy) == pytest.approx((1.5, 2.0, 0.6, 0.8))


def test_line_goal_reference_along_path() -> None:
    goal = LineGoal(start=(1.0, 1.0), end=(1.0, 3.0), heading=Heading.along_path(0.5))
    start, end = _ends(goal, (5.0, 5.0, 0.0))
    assert start == pytest.approx((1.0, 1.0, 0.0, 0.0, math.pi / 2 + 0.5, 0.0))
    assert end == pytest.approx((1.0, 3.0, 0.0, 0.0, math.pi / 2 + 0.5, 0.0))


def test_path_goal_reference() -> None:
    goal = PathGoal(waypoints=((0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 1.0)),
                    limits=Limits(v_max=1.0, a_max=math.inf))
    origin = (0.0, 0.0, 0.0)
    assert goal.duration(origin) == pytest.approx(2.0)
    start, end = _ends(goal, origin)
    assert start[:2] == pytest.approx((0.0, 0.0)) and end[:4] == pytest.approx((1, 1, 0, 0))
    r = goal.reference(1.5, origin)
    assert (r.x, r.y, r.vx, r.vy) == pytest.approx((1.0, 0.5, 0.0, 1.0))


def test_fixed_heading_profile_takes_the_short_way() -> None:
    lim = Limits(omega_max=1.0, alpha_max=2.0)
    goal = PointGoal(target=(0.0, 0.0), heading=Heading.fixed(-3.0), limits=lim)
    origin = (0.0, 0.0, 3.0)
    turn = 2.0 * math.pi - 6.0  # from 3.0 to -3.0 counter-clockwise
    assert goal.duration(origin) == pytest.approx(trapezoid_duration(turn, 1.0, 2.0))
    start, end = _ends(goal, origin)
    assert start[4:] == pytest.approx((3.0, 0.0)) and end[4:] == pytest.approx((-3.0, 0.0))
    assert goal.reference(0.5 * goal.duration(origin), origin).omega > 0.0


def test_face_point_heading_and_rate() -> None:
    goal = LineGoal(start=(0.0, 0.0), end=(2.0, 0.0), heading=Heading.face(0.0, 5.0))
    origin = (0.0, 0.0, 0.0)
    start, end = _ends(goal, origin)
    assert start[4:] == pytest.approx((math.pi / 2, 0.0))
    assert end[4] == pytest.approx(math.atan2(5.0, -2.0))
    t, h = 0.9, 1e-6
    rate = (goal.reference(t + h, origin).theta - goal.reference(t - h, origin).theta) / (2 * h)
    assert goal.reference(t, origin).omega == pytest.approx(rate, rel=1e-5)


def test_constant_rate_turns_while_moving_then_holds() -> None:
    goal = PointGoal(target=(1.0, 0.0), heading=Heading.constant_rate(0.5))
    origin = (0.0, 0.0, 0.0)
    T = goal.duration(origin)
    start, end = _ends(goal, origin)
    assert start[4:] == pytest.approx((0.0, 0.5))
    assert end[4:] == pytest.approx((0.5 * T, 0.0))
    assert goal.reference(T + 5.0, origin).theta == pytest.approx(0.5 * T)


def test_sinusoid_reference_fits_the_field_and_limits() -> None:
    lim = Limits(v_max=1.5, a_max=2.0)
    goal = sinusoid(limits=lim)
    origin = (0.0, 0.0, 0.0)
    start, end = _ends(goal, origin)
    assert start == pytest.approx((-2.5, 0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-12)
    assert end == pytest.approx((2.5, 0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-9)
    ts = np.linspace(0.0, goal.duration(origin), 2001)
    pts = np.array([goal.fn(t) for t in ts])
    assert pts[:, 1].max() == pytest.approx(1.75, abs=1e-3)  # 3.5 m peak-to-peak
    assert np.hypot(pts[:, 2], pts[:, 3]).max() <= lim.v_max + 1e-9
    acc = np.hypot(*np.diff(pts[:, 2:4], axis=0).T) / np.diff(ts)
    assert acc.max() <= lim.a_max * 1.01
    with pytest.raises(ValueError, match=r"leaves the 12\.0 m x 8\.0 m field"):
        sinusoid(center=(0.0, 3.0))


def test_trajectory_goal_refuses_too_fast_and_holds_ends() -> None:
    with pytest.raises(ValueError, match=r"exceeds Limits\.v_max"):
        TrajectoryGoal(fn=lambda t: (3.0 * t, 0.0, 3.0, 0.0), duration_s=1.0)
    goal = TrajectoryGoal(fn=lambda t: (t, 0.0, 1.0, 0.0), duration_s=1.0,
                          limits=Limits(a_max=math.inf), heading=Heading.along_path(0.0))
    after = goal.reference(2.0, (0.0, 0.0, 0.0))
    assert (after.x, after.vx, after.theta) == (1.0, 0.0, 0.0)


def test_velocity_goal_field_frame() -> None:
    goal = VelocityGoal(velocity=(1.0, 0.0), duration_s=2.0, limits=Limits(a_max=2.0))
    origin = (1.0, 2.0, 0.3)
    start, end = _ends(goal, origin)
    assert start == pytest.approx((1.0, 2.0, 0.0, 0.0, 0.3, 0.0))
    assert end == pytest.approx((2.5, 2.0, 0.0, 0.0, 0.3, 0.0))  # 1 m/s for 2 s less 0.5 s ramps
    mid = goal.reference(1.0, origin)
    assert (mid.x, mid.vx) == pytest.approx((1.75, 1.0))
    ramped = goal.reference(0.5, origin)  # the end of the ramp, a piece boundary
    assert (ramped.x, ramped.vx) == pytest.approx((1.25, 1.0))


@pytest.mark.parametrize("rate", [1.0, -2.0, 1e-4, 0.0])
def test_velocity_goal_body_frame_integrates_exactly(rate: float) -> None:
    goal = VelocityGoal(velocity=(0.8, 0.3), frame=Frame.BODY, duration_s=3.0,
                        heading=Heading.constant_rate(rate), limits=Limits(a_max=2.0))
    origin = (0.5, -1.0, 0.7)
    ts = np.linspace(0.0, 3.5, 35001)
    refs = [goal.reference(t, origin) for t in ts]
    vel = np.array([(r.vx, r.vy) for r in refs])
    # Numerical (trapezoidal) integral of the reference velocity against the closed form.
    pos = np.array(origin[:2]) + np.vstack([np.zeros(2), np.cumsum(
        0.5 * (vel[1:] + vel[:-1]) * np.diff(ts)[:, None], axis=0)])
    assert np.array([(r.x, r.y) for r in refs]) == pytest.approx(pos, abs=1e-6)
    # Body-frame velocity: the field velocity turns with the heading.
    r = goal.reference(1.0, origin)
    c, s = math.cos(r.theta), math.sin(r.theta)
    assert (r.vx, r.vy) == pytest.approx((0.8 * c - 0.3 * s, 0.8 * s + 0.3 * c))
    start, end = refs[0], goal.reference(3.0, origin)
    assert (start.x, start.y, start.vx, start.vy) == pytest.approx((0.5, -1.0, 0.0, 0.0))
    assert (end.vx, end.vy, end.omega) == pytest.approx((0.0, 0.0, 0.0))
    assert end.theta == pytest.approx(math.remainder(0.7 + 3.0 * rate, 2 * math.pi))


def test_goals_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match=r"PointGoal\.target\[0\] = nan"):
        PointGoal(target=(math.nan, 0.0))
    with pytest.raises(ValueError, match="at least 2"):
        PathGoal(waypoints=((0.0, 0.0),))
    with pytest.raises(ValueError, match=r"Limits\.v_max = 0\.0 .*allowed range \(0\.0, inf\]"):
        Limits(v_max=0.0)
    with pytest.raises(ValueError, match=r"exceeds Limits\.v_max"):
        VelocityGoal(velocity=(3.0, 0.0))
    with pytest.raises(ValueError, match="BODY-frame"):
        VelocityGoal(velocity=(1.0, 0.0), frame=Frame.BODY, heading=Heading.face(0.0, 0.0))
    with pytest.raises(ValueError, match="FACE_POINT"):
        Heading(point=(1.0, 1.0))


def test_profile_from_a_moving_start_is_continuous_and_ends_at_rest() -> None:
    d, vmax, a = 2.0, 1.5, 2.0
    for v0 in (0.5, 1.5, 3.0):  # 3.0 is clipped to v_max
        total = trapezoid_duration(d, vmax, a, v0)
        s0, w0 = trapezoid(d, vmax, a, 0.0, v0)
        assert s0 == 0.0 and w0 == pytest.approx(min(v0, vmax))
        ts = [total * k / 400 for k in range(401)]
        prof = [trapezoid(d, vmax, a, t, v0) for t in ts]
        assert prof[-1] == (d, 0.0)
        for (s1, u1), (s2, u2), t1, t2 in zip(prof, prof[1:], ts, ts[1:], strict=False):
            assert s2 >= s1 - 1e-12 and u1 <= vmax + 1e-9
            assert abs(u2 - u1) <= a * (t2 - t1) + 1e-9  # no speed jump
            # s is the integral of the speed (trapezoid rule; exact but at the phase corners)
            assert abs((s2 - s1) - 0.5 * (u1 + u2) * (t2 - t1)) < a * (t2 - t1) ** 2
    # too fast to stop at a_max: brakes harder, uniformly, and still stops on the point
    s, v = trapezoid(0.1, 1.5, 2.0, trapezoid_duration(0.1, 1.5, 2.0, 1.5), 1.5)
    assert (s, v) == (0.1, 0.0)
    # from rest the profile is the rest-to-rest one
    assert trapezoid(1.0, 1.0, 2.0, 0.5, 0.0) == trapezoid(1.0, 1.0, 2.0, 0.5)


def test_a_goal_replacing_a_moving_one_continues_at_speed() -> None:
    params = RobotParams()
    c = OmniController(params, ControlGains.tuned(params))
    plant = OmniDynamics(params)
    c.set_goal(PointGoal(target=(5.0, 0.0)))
    t = 0.0
    for _ in range(100):  # 1 s: at speed
        out = c.step((plant.x, plant.y, plant.theta), t)
        plant.step(out.u, 0.01)
        t += 0.01
    speed = math.hypot(plant.vx, plant.vy)
    assert speed > 1.0
    c.set_goal(PointGoal(target=(5.0, 0.5)))  # the target moved a little
    out = c.step((plant.x, plant.y, plant.theta), t)
    assert out.reference is not None
    assert math.hypot(out.reference.vx, out.reference.vy) > 0.8 * speed  # not from rest


def test_point_goal_keeps_its_polyline_only_for_the_same_origin() -> None:
    goal = PointGoal(target=(2.0, 1.0), heading=Heading.fixed(0.5))
    a = goal.reference(0.7, (0.0, 0.0, 0.0))
    assert goal.reference(0.7, (0.0, 0.0, 0.0)) == a
    assert goal.polyline((0.0, 0.0, 0.0)) is goal.polyline((0.0, 0.0, 1.0))  # heading unused
    moved = goal.reference(0.7, (1.0, -1.0, 0.0))  # another start: another line
    assert (moved.x, moved.y) != (a.x, a.y)
    assert goal.polyline((1.0, -1.0, 0.0))[0][0] == (1.0, -1.0)
    assert goal.reference(0.7, (0.0, 0.0, 0.0)) == a
    assert goal == PointGoal(target=(2.0, 1.0), heading=Heading.fixed(0.5))  # fields only


def test_clamped_cubic_is_scipy_s_clamped_cubic_spline() -> None:
    from scipy.interpolate import CubicSpline

    from omni_control.spline import ClampedCubic

    rng = np.random.default_rng(7)
    for n in (2, 3, 5, 12):
        t = np.cumsum(rng.uniform(0.05, 1.5, n)) - 0.3
        y = rng.uniform(-4.0, 4.0, n)
        ours = ClampedCubic(list(t), list(y))
        ref = CubicSpline(t, y, bc_type="clamped")
        slope = ref.derivative()
        # the knots, between them, and beyond both ends (the end pieces extended)
        for s in [*t, *rng.uniform(t[0] - 0.5, t[-1] + 0.5, 60)]:
            assert abs(ours.value(float(s)) - float(ref(s))) < 1e-9
            assert abs(ours.slope(float(s)) - float(slope(s))) < 1e-9
        assert abs(ours.slope(float(t[0]))) < 1e-12 and abs(ours.slope(float(t[-1]))) < 1e-12
    for bad_t, bad_y in (([0.0], [1.0]), ([0.0, 1.0], [1.0]), ([0.0, 0.0], [1.0, 2.0]),
                         ([1.0, 0.5], [1.0, 2.0])):
        with pytest.raises(ValueError, match="clamped cubic"):
            ClampedCubic(bad_t, bad_y)
