"""Tests of omni_kinematics against the chapter's eq. 10-22 and 39-40."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from omni_kinematics.dynamics import OmniDynamics, force_matrix
from omni_kinematics.geometry import (
    RobotParams,
    body_velocity,
    drive_direction_rows,
    drive_directions,
    wheel_angles,
    wheel_matrix,
    wheel_matrix_inverse,
    wheel_speeds,
    wrap_angle,
)
from omni_kinematics.odometry import (
    PassiveOdometry,
    passive_wheel_matrix,
    passive_wheel_matrix_inverse,
)

P = RobotParams()
S3 = math.sqrt(3.0)
PI3 = math.pi / 3.0

speeds = st.floats(-10.0, 10.0, allow_nan=False)
headings = st.floats(-50.0, 50.0, allow_nan=False)


def eq10_matrix(th: float, L: float) -> np.ndarray:
    """Eq. 10 exactly as printed."""
    return np.array(
        [
            [-math.sin(th), math.cos(th), L],
            [-math.sin(PI3 - th), -math.cos(PI3 - th), L],
            [math.sin(PI3 + th), -math.cos(PI3 + th), L],
        ]
    )


def assert_roundtrip(back: np.ndarray, s: np.ndarray) -> None:
    scale = float(np.linalg.norm(s))
    assert np.linalg.norm(back - s) <= 1e-9 * scale + 1e-300
    np.testing.assert_allclose(back, s, rtol=1e-9, atol=1e-12 * (1.0 + scale))


# --- wrap_angle -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        (0.0, 0.0),
        (math.pi, -math.pi),
        (-math.pi, -math.pi),
        (3.0 * math.pi / 2.0, -math.pi / 2.0),
        (-7.0, -7.0 + 2.0 * math.pi),
        # Just beyond +-pi: (a + pi) % (2 pi) - pi would round both of these to the wrong end.
        (math.nextafter(-math.pi, -math.inf), math.nextafter(math.pi, 0.0)),
        (math.nextafter(math.pi, 0.0), math.nextafter(math.pi, 0.0)),
    ],
)
def test_wrap_angle_values(a: float, expected: float) -> None:
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)
    assert -math.pi <= wrap_angle(a) < math.pi


@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    k = (a - w) / (2.0 * math.pi)
    assert abs(k - round(k)) < 1e-6
    assert wrap_angle(w) == w


@pytest.mark.parametrize("a", [math.nan, math.inf, -math.inf])
def test_wrap_angle_rejects_non_finite(a: float) -> None:
    with pytest.raises(ValueError, match="not finite"):
        wrap_angle(a)


# --- RobotParams ------------------------------------------------------------------------------


def test_params_defaults_and_frozen() -> None:
    assert (P.L, P.r, P.m, P.J) == (0.20, 0.04, 20.0, 0.6)
    assert (P.alpha, P.beta, P.u_max) == (2.5, 23.0, 24.0)
    assert (P.odo_L, P.odo_r, P.odo_offset) == (0.17, 0.025, PI3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.L = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value"),
    [("L", math.nan), ("r", -0.04), ("m", 0.0), ("J", math.inf), ("alpha", -1.0),
     ("beta", 0.0), ("u_max", -24.0), ("odo_L", math.nan), ("odo_r", 0.0),
     ("odo_offset", math.nan), ("m", "heavy"), ("L", True)],
)
def test_params_reject_bad_values(field: str, value: object) -> None:
    with pytest.raises(ValueError) as err:
        RobotParams(**{field: value})  # type: ignore[arg-type]
    msg = str(err.value)
    assert f"RobotParams.{field}" in msg
    assert repr(value) in msg or str(value) in msg
    assert "finite" in msg


def test_params_negative_offset_allowed_and_ints_become_floats() -> None:
    p = RobotParams(odo_offset=-1.0, m=25)
    assert p.odo_offset == -1.0
    assert isinstance(p.m, float)
    assert p.m == 25.0


def test_params_from_mapping() -> None:
    p = RobotParams.from_mapping({"m": 18.5, "beta": 20.0})
    assert (p.m, p.beta, p.L) == (18.5, 20.0, 0.20)
    with pytest.raises(ValueError) as err:
        RobotParams.from_mapping({"m": 18.5, "mass": 3.0})
    assert "'mass'" in str(err.value)
    assert "3.0" in str(err.value)
    assert "allowed keys" in str(err.value)
    assert "odo_offset" in str(err.value)
    with pytest.raises(ValueError, match=r"RobotParams\.r = -1\.0"):
        RobotParams.from_mapping({"r": -1.0})


# --- geometry, eq. 2-11 -----------------------------------------------------------------------


def test_drive_directions_are_tangents() -> None:
    D = drive_directions(0.0)
    expected = [(0.0, 1.0), (-S3 / 2.0, -0.5), (S3 / 2.0, -0.5)]
    np.testing.assert_allclose(D, expected, atol=1e-15)
    # Tangent: perpendicular to the mounting vectors P_oi of eq. 2, counter-clockwise sense.
    P_o = np.array([[1.0, 0.0], [-0.5, S3 / 2.0], [-0.5, -S3 / 2.0]])
    np.testing.assert_allclose(np.sum(D * P_o, axis=1), 0.0, atol=1e-15)
    np.testing.assert_allclose(P_o[:, 0] * D[:, 1] - P_o[:, 1] * D[:, 0], 1.0)
    # Rotating the robot rotates the directions.
    th = 0.7
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    np.testing.assert_allclose(drive_directions(th), D @ R.T, atol=1e-15)
    assert wheel_angles(0.5) == pytest.approx((0.5, 0.5 + 2 * math.pi / 3, 0.5 + 4 * math.pi / 3))


# (theta, vx, vy, omega) -> wheel speeds, each row of eq. 10 evaluated by hand.
HAND_CASES = [
    # theta = 0: rows are (vy + L w), (-sqrt3/2 vx - vy/2 + L w), (sqrt3/2 vx - vy/2 + L w).
    (0.0, 1.0, 0.0, 0.0, (0.0, -S3 / 2.0, S3 / 2.0)),
    (0.0, 0.0, 2.0, 0.0, (2.0, -1.0, -1.0)),
    (0.0, 0.5, -1.0, 3.0, (-1.0 + 0.6, -S3 / 4.0 + 0.5 + 0.6, S3 / 4.0 + 0.5 + 0.6)),
    # theta = pi/6: sin(pi/3 - th) = 1/2, cos = sqrt3/2; sin(pi/3 + th) = 1, cos = 0.
    (math.pi / 6.0, 1.0, 2.0, 0.0, (-0.5 + S3, -0.5 - S3, 1.0)),
    # theta = pi/2: rows (-vx + L w), (vx/2 - sqrt3/2 vy + L w), (vx/2 + sqrt3/2 vy + L w).
    (math.pi / 2.0, 1.0, 1.0, -1.0, (-1.0 - 0.2, 0.5 - S3 / 2.0 - 0.2, 0.5 + S3 / 2.0 - 0.2)),
]


@pytest.mark.parametrize(("th", "vx", "vy", "w", "ground"), HAND_CASES)
def test_eq10_hand_values(
    th: float, vx: float, vy: float, w: float, ground: tuple[float, float, float]
) -> None:
    phi = wheel_speeds(vx, vy, w, th, P.L, P.r)
    np.testing.assert_allclose(phi, np.array(ground) / P.r, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("th", [0.0, math.pi / 6.0, math.pi / 2.0, -2.5, 3.0, 11.0])
def test_eq10_printed_matrix(th: float) -> None:
    vx, vy, w = 0.8, -0.3, 2.1
    expected = [
        (-math.sin(th) * vx + math.cos(th) * vy + P.L * w) / P.r,
        (-math.sin(PI3 - th) * vx - math.cos(PI3 - th) * vy + P.L * w) / P.r,
        (math.sin(PI3 + th) * vx - math.cos(PI3 + th) * vy + P.L * w) / P.r,
    ]
    np.testing.assert_allclose(wheel_speeds(vx, vy, w, th, P.L, P.r), expected, rtol=1e-12)
    np.testing.assert_allclose(wheel_matrix(th, P.L), eq10_matrix(th, P.L), atol=1e-15)


@given(speeds, speeds, speeds, headings)
def test_body_velocity_inverts_wheel_speeds(vx: float, vy: float, w: float, th: float) -> None:
    phi = wheel_speeds(vx, vy, w, th, P.L, P.r)
    assert_roundtrip(np.array(body_velocity(phi, th, P.L, P.r)), np.array([vx, vy, w]))
    # Same for a non-zero offset and the matrix form.
    phi = wheel_speeds(vx, vy, w, th, 0.3, 0.05, offset=1.1)
    assert_roundtrip(np.array(body_velocity(phi, th, 0.3, 0.05, offset=1.1)), np.array([vx, vy, w]))
    np.testing.assert_allclose(
        wheel_matrix_inverse(th, 0.3, 1.1) @ wheel_matrix(th, 0.3, 1.1), np.eye(3), atol=1e-12
    )


@given(speeds, speeds, speeds, headings)
def test_passive_matrix_roundtrip(vx: float, vy: float, w: float, th: float) -> None:
    s = np.array([vx, vy, w])
    phi = passive_wheel_matrix(th, P.odo_L, P.odo_r) @ s
    assert_roundtrip(passive_wheel_matrix_inverse(th, P.odo_L, P.odo_r) @ phi, s)


@given(speeds, headings)
def test_pure_rotation_equal_speeds(w: float, th: float) -> None:
    phi = wheel_speeds(0.0, 0.0, w, th, P.L, P.r)
    np.testing.assert_allclose(phi, np.full(3, P.L * w / P.r), rtol=1e-12, atol=1e-12)


@given(speeds, speeds, headings)
def test_pure_translation_sums_to_zero(vx: float, vy: float, th: float) -> None:
    phi = wheel_speeds(vx, vy, 0.0, th, P.L, P.r)
    assert abs(phi.sum()) <= 1e-12 * (1.0 + float(np.abs(phi).max()))
    if math.hypot(vx, vy) > 1e-3:
        assert float(np.abs(phi).max()) > 0.0


def test_body_velocity_rejects_wrong_length() -> None:
    with pytest.raises(ValueError, match="3 are needed"):
        body_velocity([1.0, 2.0], 0.0, P.L, P.r)


# --- dynamics, eq. 12-22 ----------------------------------------------------------------------


@pytest.mark.parametrize("th", [0.0, 0.4, -2.5, 2.0 * math.pi / 3.0])
def test_force_matrix_and_damping_identity(th: float) -> None:
    L = P.L
    eq16 = np.array(
        [
            [-math.sin(th), -math.sin(PI3 - th), math.sin(PI3 + th)],
            [math.cos(th), -math.cos(PI3 - th), -math.cos(PI3 + th)],
            [L, L, L],
        ]
    )
    Pm = force_matrix(th, L)
    np.testing.assert_allclose(Pm, eq16, atol=1e-15)
    np.testing.assert_allclose(Pm, wheel_matrix(th, L).T, atol=1e-15)
    D = drive_directions(th)
    np.testing.assert_allclose(D.T @ D, 1.5 * np.eye(2), atol=1e-15)  # sum D_i D_i^T = 3/2 I
    np.testing.assert_allclose(D.sum(axis=0), 0.0, atol=1e-15)
    np.testing.assert_allclose(Pm @ wheel_matrix(th, L), np.diag([1.5, 1.5, 3 * L * L]), atol=1e-15)


def test_eq15_matches_per_wheel_forces_eq14() -> None:
    dyn = OmniDynamics(P, 1.0, -2.0, 0.9, vx=0.7, vy=-0.4, omega=1.3)
    u = (10.0, -4.0, 30.0)  # the 30 V is clipped to 24 V in both
    per_wheel = force_matrix(dyn.theta, P.L) @ dyn.wheel_forces(u) / np.array([P.m, P.m, P.J])
    np.testing.assert_allclose(dyn.acceleration(u), per_wheel, rtol=1e-12)
    # Eq. 15 by hand: alpha P U - 3 beta / 2 [vx, vy, 2 L^2 omega].
    uc = np.array([10.0, -4.0, 24.0])
    eq15 = P.alpha * force_matrix(dyn.theta, P.L) @ uc - 1.5 * P.beta * np.array(
        [0.7, -0.4, 2 * P.L**2 * 1.3]
    )
    np.testing.assert_allclose(dyn.acceleration(u), eq15 / np.array([P.m, P.m, P.J]), rtol=1e-12)


def test_eq19_straight_line_closed_form() -> None:
    u2 = 6.0
    tau = 2.0 * P.m / (3.0 * P.beta)
    v_inf = 2.0 * S3 * P.alpha * u2 / (3.0 * P.beta)
    # The chapter's eq. 19 has +sqrt(3) alpha U2; with counter-clockwise drive directions
    # U = (0, U2, -U2) pushes towards -x.
    v_inf = -v_inf
    a0 = OmniDynamics(P).acceleration((0.0, u2, -u2))
    np.testing.assert_allclose(a0, [-S3 * P.alpha * u2 / P.m, 0.0, 0.0], atol=1e-14)
    dyn = OmniDynamics(P)
    dt = 0.01
    for k in range(1, 301):
        dyn.step((0.0, u2, -u2), dt)
        t = k * dt
        x = v_inf * (t - tau * (1.0 - math.exp(-t / tau)))
        v = v_inf * (1.0 - math.exp(-t / tau))
        assert dyn.x == pytest.approx(x, rel=1e-6)
        assert dyn.vx == pytest.approx(v, rel=1e-6)
        assert abs(dyn.y) < 1e-12 and abs(dyn.vy) < 1e-12
        assert abs(dyn.theta) < 1e-12 and abs(dyn.omega) < 1e-12


def test_eq22_pure_rotation_closed_form() -> None:
    u = 5.0
    tau = P.J / (3.0 * P.beta * P.L**2)
    w_inf = P.alpha * u / (P.beta * P.L)  # alpha kept; the chapter's eq. 22 drops it
    dyn = OmniDynamics(P, 0.5, -0.5, 0.3)
    dt = 0.005
    for k in range(1, 401):
        dyn.step((u, u, u), dt)
        t = k * dt
        th = 0.3 + w_inf * (t - tau * (1.0 - math.exp(-t / tau)))
        assert dyn.omega == pytest.approx(w_inf * (1.0 - math.exp(-t / tau)), rel=1e-6)
        assert abs(wrap_angle(dyn.theta - th)) < 1e-6 * abs(th)
        assert -math.pi <= dyn.theta < math.pi
        assert dyn.x == pytest.approx(0.5, abs=1e-12) and dyn.y == pytest.approx(-0.5, abs=1e-12)


def test_steady_state_wheel_speeds() -> None:
    u = (5.0, -8.0, 3.0)  # sum 0: no spin, so all wheel forces vanish at steady state
    dyn = OmniDynamics(P, theta=0.7)
    dyn.step(u, 10.0)  # ~17 time constants
    np.testing.assert_allclose(dyn.wheel_ground_speeds(), P.alpha * np.array(u) / P.beta, rtol=1e-6)
    np.testing.assert_allclose(dyn.wheel_forces(u), 0.0, atol=1e-6)
    assert dyn.theta == pytest.approx(0.7, abs=1e-12)


def kinetic_energy(dyn: OmniDynamics) -> float:
    return 0.5 * P.m * (dyn.vx**2 + dyn.vy**2) + 0.5 * P.J * dyn.omega**2


def test_energy_balance_and_passivity() -> None:
    # d/dt (m v^2 / 2 + J w^2 / 2) = f . V (= S_dot^T P f); check by trapezoid over 2 s.
    u = (10.0, -4.0, 6.0)
    dyn = OmniDynamics(P, theta=-1.0)
    dt = 1e-3
    work = 0.0
    power = float(dyn.wheel_forces(u) @ dyn.wheel_ground_speeds())
    for _ in range(2000):
        dyn.step(u, dt)
        new_power = float(dyn.wheel_forces(u) @ dyn.wheel_ground_speeds())
        work += 0.5 * dt * (power + new_power)
        power = new_power
    assert kinetic_energy(dyn) > 1.0
    assert work == pytest.approx(kinetic_energy(dyn), rel=1e-5)
    # With no voltage the energy can only fall, at the rate beta |V|^2.
    e = kinetic_energy(dyn)
    for _ in range(100):
        rate = -P.beta * float(dyn.wheel_ground_speeds() @ dyn.wheel_ground_speeds())
        dyn.step((0.0, 0.0, 0.0), 0.01)
        e_new = kinetic_energy(dyn)
        assert e_new < e
        assert (e_new - e) / 0.01 < 0.5 * rate  # the rate only slows as the robot coasts down
        e = e_new


def test_voltage_clipping() -> None:
    a, b = OmniDynamics(P), OmniDynamics(P)
    a.step((100.0, -100.0, 0.0), 0.5)
    b.step((P.u_max, -P.u_max, 0.0), 0.5)
    np.testing.assert_array_equal(a.state, b.state)
    assert float(np.abs(a.state).max()) > 0.1


@pytest.mark.parametrize("u", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1.0, 2.0)])
def test_bad_voltage_raises_and_keeps_state(u: tuple[float, ...]) -> None:
    dyn = OmniDynamics(P, 1.0, 2.0, 0.5, vx=0.3, omega=-0.2)
    before = dyn.state.copy()
    with pytest.raises(ValueError, match="voltage"):
        dyn.step(u, 0.01)
    np.testing.assert_array_equal(dyn.state, before)
    assert np.all(np.isfinite(dyn.state))


@pytest.mark.parametrize("dt", [math.nan, -0.01, math.inf])
def test_bad_dt_raises_and_keeps_state(dt: float) -> None:
    dyn = OmniDynamics(P, vx=0.3)
    before = dyn.state.copy()
    with pytest.raises(ValueError, match="dt"):
        dyn.step((1.0, 1.0, 1.0), dt)
    np.testing.assert_array_equal(dyn.state, before)


def test_substeps_do_not_change_the_answer() -> None:
    a, b = OmniDynamics(P, theta=0.2), OmniDynamics(P, theta=0.2)
    u = (12.0, -3.0, 7.0)
    a.step(u, 0.1)
    for _ in range(100):
        b.step(u, 0.001)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-12, atol=1e-14)
    assert a.state.shape == (6,)


# --- odometry, eq. 39-40 ----------------------------------------------------------------------


def eq39_printed(t: float, r: float, L: float) -> np.ndarray:
    """Eq. 39 as printed: rows x_dot, y_dot, theta_dot per (phi1_dot, phi2_dot, phi3_dot)."""
    k = r / (3.0 * math.sin(PI3))
    return np.array(
        [
            [k * (math.cos(PI3 + t) - math.cos(PI3 - t)), k * (-math.cos(t) - math.cos(PI3 + t)),
             k * (math.cos(t) + math.cos(PI3 - t))],
            [k * (math.sin(PI3 - t) - math.sin(PI3 + t)), k * (-math.sin(t) - math.sin(PI3 + t)),
             k * (math.sin(t) - math.sin(PI3 - t))],
            [r / (3.0 * L)] * 3,
        ]
    )


@pytest.mark.parametrize("th", [0.0, 0.3, -2.5, math.pi / 2.0, 4.0])
def test_eq39_against_general_inverse(th: float) -> None:
    r, L = P.odo_r, P.odo_L
    printed = eq39_printed(th, r, L)
    corrected = printed.copy()
    corrected[1, 0] = r / (3.0 * math.sin(PI3)) * (math.sin(PI3 - th) + math.sin(PI3 + th))
    # Printed rows are the inverse for wheels at 0, 2pi/3, 4pi/3 except for one term: y, phi1.
    inv0 = passive_wheel_matrix_inverse(th, L, r, offset=0.0)
    mask = np.ones((3, 3), dtype=bool)
    mask[1, 0] = False
    np.testing.assert_allclose(inv0[mask], printed[mask], atol=1e-14)
    np.testing.assert_allclose(inv0, corrected, atol=1e-14)
    assert abs(printed[1, 0] - inv0[1, 0]) > 1e-3  # the printed sign really is wrong
    # For the passive wheels at offset pi/3, eq. 39 (corrected) holds with theta + pi/3.
    corrected_off = eq39_printed(th + PI3, r, L)
    corrected_off[1, 0] = r / (3 * math.sin(PI3)) * (math.sin(-th) + math.sin(2 * PI3 + th))
    np.testing.assert_allclose(passive_wheel_matrix_inverse(th, L, r), corrected_off, atol=1e-14)


def test_eq40_heading_from_angle_sum() -> None:
    odo = PassiveOdometry(P)
    odo.update((0.0, 0.0, 0.0))
    rng = np.random.default_rng(4)
    angles = np.zeros(3)
    for _ in range(50):
        angles += rng.normal(0.0, 0.2, 3)
        odo.update(tuple(angles))
    expected = P.odo_r / (3.0 * P.odo_L) * float(angles.sum())
    assert abs(wrap_angle(odo.theta - expected)) < 1e-12
    assert abs(expected) > 0.01


def test_odometry_latch_rotation_and_constant_twist_arc() -> None:
    odo = PassiveOdometry(P, 1.0, 2.0, 0.5)
    assert odo.update((100.0, -3.0, 7.0)) == (1.0, 2.0, 0.5)  # first call only latches
    # Spin in place: equal increments.
    d = 0.4 * P.odo_L / P.odo_r  # gives 0.4 rad of heading
    x, y, th = odo.update((100.0 + d, -3.0 + d, 7.0 + d))
    assert (x, y) == pytest.approx((1.0, 2.0), abs=1e-15)
    assert th == pytest.approx(0.9, abs=1e-12)
    assert odo.distance == pytest.approx(0.0, abs=1e-15)
    assert odo.rotation == pytest.approx(0.4, abs=1e-12)
    # One large increment of constant body twist (vb = (0.6, 0.2) m/s, w = 1.5 rad/s, 1 s) must
    # land on the exact arc, not on the midpoint-heading approximation.
    odo = PassiveOdometry(P, 0.0, 0.0, 0.3)
    odo.update((0.0, 0.0, 0.0))
    vb, w, T = np.array([0.6, 0.2]), 1.5, 1.0
    dphi = passive_wheel_matrix(0.0, P.odo_L, P.odo_r) @ np.array([vb[0], vb[1], w]) * T
    x, y, th = odo.update(tuple(dphi))
    # Exact: integral of R(0.3 + w t) vb dt.
    ex = (vb[0] * (math.sin(0.3 + w * T) - math.sin(0.3)) + vb[1] * (
        math.cos(0.3 + w * T) - math.cos(0.3))) / w
    ey = (-vb[0] * (math.cos(0.3 + w * T) - math.cos(0.3)) + vb[1] * (
        math.sin(0.3 + w * T) - math.sin(0.3))) / w
    assert (x, y) == pytest.approx((ex, ey), abs=1e-12)
    assert th == pytest.approx(0.3 + w * T, abs=1e-12)
    assert odo.distance == pytest.approx(float(np.linalg.norm(vb)) * T, rel=1e-12)
    twist = odo.body_twist(tuple(dphi / 2.0), 0.5)
    assert twist == pytest.approx((0.6, 0.2, 1.5), rel=1e-12)


def path(t: np.ndarray) -> tuple[np.ndarray, ...]:
    """A figure-eight with varying heading: pose and its time derivative (field frame)."""
    x, xd = 2.5 * np.sin(0.3 * t), 0.75 * np.cos(0.3 * t)
    y, yd = 1.5 * np.sin(0.6 * t), 0.9 * np.cos(0.6 * t)
    th, thd = 0.3 * t + 0.8 * np.sin(0.5 * t), 0.3 + 0.4 * np.cos(0.5 * t)
    return x, y, th, xd, yd, thd


def passive_rates(t: np.ndarray) -> np.ndarray:
    """Eq. 11 for the passive wheels, written out here: rates (len(t), 3)."""
    _, _, th, xd, yd, thd = path(t)
    cols = []
    for a in (PI3, PI3 + 2 * math.pi / 3, PI3 + 4 * math.pi / 3):
        cols.append((-np.sin(th + a) * xd + np.cos(th + a) * yd + P.odo_L * thd) / P.odo_r)
    return np.stack(cols, axis=1)


def test_odometry_follows_long_curved_path() -> None:
    rate_hz, T = 100.0, 20.0
    n = round(T * rate_hz)
    t = np.arange(n + 1) / rate_hz
    # Encoder angles: 6-point Gauss-Legendre on each 10 ms interval (error ~ h^12).
    nodes, weights = np.polynomial.legendre.leggauss(6)
    h = 1.0 / rate_hz
    tq = t[:-1, None] + 0.5 * h * (nodes[None, :] + 1.0)
    inc = 0.5 * h * np.einsum("q,kqi->ki", weights, passive_rates(tq.ravel()).reshape(n, 6, 3))
    start = np.array([12.0, -4.0, 0.5])  # encoders are not zero at start-up
    angles = start + np.vstack([np.zeros(3), np.cumsum(inc, axis=0)])
    speed = np.hypot(*path(tq.ravel())[3:5]).reshape(n, 6)
    length = float(np.sum(0.5 * h * speed @ weights))
    assert length >= 10.0

    x, y, th, *_ = path(t)
    assert float(np.ptp(th)) > 3.0  # heading really varies
    odo = PassiveOdometry(P, float(x[0]), float(y[0]), float(th[0]))
    err_pos, err_th = 0.0, 0.0
    for k in range(n + 1):
        px, py, pth = odo.update(tuple(angles[k]))
        err_pos = max(err_pos, math.hypot(px - x[k], py - y[k]))
        err_th = max(err_th, abs(wrap_angle(pth - th[k])))
    assert err_pos < 1e-3
    assert math.hypot(odo.x - x[-1], odo.y - y[-1]) < 1e-3
    assert err_th < 1e-9
    assert odo.distance == pytest.approx(length, rel=1e-4)


def test_odometry_rejects_bad_angles_and_keeps_state() -> None:
    odo = PassiveOdometry(P, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        odo.update((math.nan, 0.0, 0.0))  # even the latching call is refused
    odo.update((0.0, 0.0, 0.0))
    odo.update((1.0, 2.0, 3.0))
    before = (odo.x, odo.y, odo.theta, odo.distance)
    for bad in [(math.nan, 2.0, 3.0), (1.0, math.inf, 3.0), (1.0, 2.0)]:
        with pytest.raises(ValueError):
            odo.update(bad)
        assert (odo.x, odo.y, odo.theta, odo.distance) == before
    # The next good reading continues from the last good one, as if the bad ones never came.
    ref = PassiveOdometry(P, 1.0, 1.0, 0.0)
    for a in [(0.0, 0.0, 0.0), (1.0, 2.0, 3.0), (1.5, 2.5, 2.0)]:
        ref.update(a)
    assert odo.update((1.5, 2.5, 2.0)) == pytest.approx((ref.x, ref.y, ref.theta), abs=1e-15)
    with pytest.raises(ValueError, match="dt"):
        odo.body_twist((0.0, 0.0, 0.0), 0.0)


def test_odometry_reset_keeps_latch() -> None:
    odo = PassiveOdometry(P)
    odo.update((0.0, 0.0, 0.0))
    odo.update((3.0, -1.0, 0.5))
    dist = odo.distance
    odo.reset(5.0, -2.0, 4.0)
    assert (odo.x, odo.y) == (5.0, -2.0)
    assert odo.theta == pytest.approx(4.0 - 2.0 * math.pi)
    assert odo.distance == dist
    # No motion since the last reading: the pose stays where it was reset.
    assert odo.update((3.0, -1.0, 0.5)) == pytest.approx((5.0, -2.0, 4.0 - 2.0 * math.pi))
    with pytest.raises(ValueError, match="finite"):
        odo.reset(math.nan, 0.0, 0.0)


def test_drive_direction_rows_are_drive_directions_as_floats() -> None:
    rng = np.random.default_rng(3)
    for theta in [0.0, -0.0, math.pi, -math.pi, *rng.uniform(-10.0, 10.0, 200)]:
        for offset in (0.0, math.pi / 3.0):
            rows = drive_direction_rows(float(theta), offset)
            assert all(type(v) is float for row in rows for v in row)
            assert np.array(rows).tobytes() == drive_directions(float(theta), offset).tobytes()


def test_set_yaw_gives_yaw_to_quaternions_values() -> None:
    from geometry_msgs.msg import Quaternion

    from omni_runtime.convert import set_yaw, yaw_to_quaternion

    for yaw in (0.0, 0.3, -2.9, math.pi, -math.pi, 7.0):
        q = Quaternion()
        set_yaw(q, yaw)
        assert q == yaw_to_quaternion(yaw)
        assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
