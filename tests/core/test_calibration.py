"""Tests of omni_control.calibration against the chapter's eq. 18-24 and Fig. 6-7."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from omni_control.calibration import (
    PARAMETER_NAMES,
    PROJECTED_GAIN,
    CalibrationResult,
    DynamicsPlant,
    MotorFit,
    StepResponse,
    evaluate_loop,
    fit_motor,
    heading_loop,
    line_constants,
    line_step,
    plot_step_responses,
    position_loop,
    ramp_response,
    rotation_constants,
    rotation_step,
    search_gains,
    simulate_loop,
    step_metrics,
    summary_table,
    write_parameter_file,
)
from omni_control.controller import ControlGains
from omni_kinematics.geometry import RobotParams

DEFAULT = RobotParams()
HEAVY = RobotParams(L=0.25, m=35.0, J=1.2, alpha=4.0, beta=15.0)
# Record lengths of 5 or more time constants: tau = 0.58 s / 1.56 s (line), 0.22 s / 0.43 s (turn).
DURATIONS = {DEFAULT: (3.0, 2.0), HEAVY: (8.0, 2.0)}
U_LINE, U_TURN = 6.0, 4.0


def experiments(p: RobotParams, sigma: float = 0.0,
                seed: int = 0) -> tuple[StepResponse, StepResponse]:
    plant = DynamicsPlant(p, (sigma, sigma, sigma), seed=seed)
    d_line, d_turn = DURATIONS[p]
    return line_step(plant, U_LINE, d_line), rotation_step(plant, U_TURN, d_turn)


@pytest.fixture(scope="module")
def exact_fit() -> MotorFit:
    line, turn = experiments(DEFAULT)
    return fit_motor(line, turn, DEFAULT.L, m=DEFAULT.m)


@pytest.fixture(scope="module")
def result(exact_fit: MotorFit) -> CalibrationResult:
    return search_gains(exact_fit)


# --- experiments and closed forms -------------------------------------------------------------


def test_line_closed_form_matches_dynamics() -> None:
    line, _ = experiments(DEFAULT)
    v_inf, tau = line_constants(DEFAULT.alpha, DEFAULT.beta, DEFAULT.m, U_LINE)
    assert tau == pytest.approx(2.0 * DEFAULT.m / (3.0 * DEFAULT.beta))
    assert np.max(np.abs(line.x - ramp_response(line.t, v_inf, tau))) < 1e-6
    assert line.x[-1] > 1.0  # it did move: about 1.8 m in 3 s


def test_rotation_closed_form_keeps_alpha() -> None:
    _, turn = experiments(DEFAULT)
    w_inf, tau_r = rotation_constants(DEFAULT.alpha, DEFAULT.beta, DEFAULT.J, DEFAULT.L, U_TURN)
    assert w_inf == pytest.approx(DEFAULT.alpha * U_TURN / (DEFAULT.beta * DEFAULT.L))
    # The heading passes pi, so this also checks the unwrapping.
    assert turn.x[-1] > math.pi
    assert np.max(np.abs(turn.x - ramp_response(turn.t, w_inf, tau_r))) < 1e-6


@pytest.mark.parametrize("p", [DEFAULT, HEAVY], ids=["default", "heavy"])
def test_fit_is_exact_without_noise(p: RobotParams) -> None:
    line, turn = experiments(p)
    f = fit_motor(line, turn, p.L, m=p.m)
    assert (f.alpha, f.beta, f.J) == pytest.approx((p.alpha, p.beta, p.J), rel=1e-6)
    assert f.known == "m" and abs(f.consistency) < 1e-6 and f.line.rms < 1e-6


@pytest.mark.parametrize("p", [DEFAULT, HEAVY], ids=["default", "heavy"])
def test_fit_within_two_percent_with_noise(p: RobotParams) -> None:
    line, turn = experiments(p, sigma=0.001, seed=7)
    f = fit_motor(line, turn, p.L, m=p.m)
    assert (f.alpha, f.beta, f.J) == pytest.approx((p.alpha, p.beta, p.J), rel=0.02)
    assert f.line.rms == pytest.approx(0.001, rel=0.3)  # the residual is the noise


@pytest.mark.parametrize("p", [DEFAULT, HEAVY], ids=["default", "heavy"])
def test_fit_from_catalogue_alpha_or_known_inertia(p: RobotParams) -> None:
    line, turn = experiments(p, sigma=0.001, seed=3)
    f = fit_motor(line, turn, p.L, alpha=p.alpha)
    assert f.known == "alpha"
    assert (f.beta, f.m, f.J) == pytest.approx((p.beta, p.m, p.J), rel=0.02)
    g = fit_motor(*experiments(p), p.L, J=p.J)
    assert (g.alpha, g.beta, g.m) == pytest.approx((p.alpha, p.beta, p.m), rel=1e-6)


def test_fit_needs_one_absolute_quantity() -> None:
    line, turn = experiments(DEFAULT)
    with pytest.raises(ValueError, match=r"supply m .*kg.* or alpha .*N/V"):
        fit_motor(line, turn, DEFAULT.L)
    with pytest.raises(ValueError, match="got m and alpha"):
        fit_motor(line, turn, DEFAULT.L, m=20.0, alpha=2.5)


@pytest.mark.parametrize("bad", [0.0, -20.0, math.nan, math.inf])
def test_fit_refuses_non_positive_mass(bad: float) -> None:
    line, turn = experiments(DEFAULT)
    with pytest.raises(ValueError, match=r"fit_motor\.m = .* allowed range \(0\.0, inf\), in kg"):
        fit_motor(line, turn, DEFAULT.L, m=bad)


def test_fit_refuses_swapped_or_backwards_experiments() -> None:
    line, turn = experiments(DEFAULT)
    with pytest.raises(ValueError, match=r"'line'.*'rotation'"):
        fit_motor(turn, line, DEFAULT.L, m=20.0)
    backwards = StepResponse(line.t, -line.x, line.u, "line")
    with pytest.raises(ValueError, match="direction of u"):
        fit_motor(backwards, turn, DEFAULT.L, m=20.0)


def test_step_response_refuses_bad_records() -> None:
    t = np.linspace(0.0, 1.0, 20)
    x = t**2
    with pytest.raises(ValueError, match=r"non-finite.*index 5"):
        StepResponse(t, np.where(np.arange(20) == 5, np.nan, x), 6.0, "line")
    with pytest.raises(ValueError, match="empty record"):
        StepResponse(np.array([]), np.array([]), 6.0, "line")
    with pytest.raises(ValueError, match="t has 20 samples but x has 19"):
        StepResponse(t, x[:-1], 6.0, "line")
    with pytest.raises(ValueError, match="strictly increasing"):
        StepResponse(t[::-1], x, 6.0, "line")
    with pytest.raises(ValueError, match=r"u = 0\.0"):
        StepResponse(t, x, 0.0, "line")
    with pytest.raises(ValueError, match="'line' or 'rotation'"):
        StepResponse(t, x, 6.0, "spin")  # type: ignore[arg-type]


def test_plant_with_wrong_pose_shape_is_refused() -> None:
    class FlatPlant:
        def run(self, u: tuple[float, float, float], duration: float,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
            t = np.arange(0.0, duration, dt)
            return t, np.zeros((t.size, 2))

    with pytest.raises(ValueError, match=r"FlatPlant.run returned poses of shape .*\(N, 3\)"):
        line_step(FlatPlant(), 6.0, 1.0)


# --- transfer functions -----------------------------------------------------------------------


def test_position_loop_is_eq21() -> None:
    a, b, m, kp, ki, kd = 2.5, 23.0, 20.0, 1.0, 1.0, 10.0
    tf = position_loop(a, b, m, kp, ki, kd)
    s3a = math.sqrt(3.0) * a
    by_hand = [m, 1.5 * b + s3a * kd, s3a * kp, s3a * ki]  # eq. 21's denominator
    assert np.allclose(tf.den / tf.den[0] * m, by_hand)
    assert np.allclose(np.sort_complex(tf.poles), np.sort_complex(np.roots(by_hand)))
    assert np.polyval(tf.num, 0.0) / np.polyval(tf.den, 0.0) == pytest.approx(1.0)
    # H_PID H_P / (1 + H_PID H_P) at a test frequency equals the printed closed form.
    s = 0.7 + 1.3j
    open_loop = (kp + ki / s + kd * s) * s3a / (m * s**2 + 1.5 * b * s)
    value = np.polyval(tf.num, s) / np.polyval(tf.den, s)
    assert value == pytest.approx(open_loop / (1.0 + open_loop))


def test_heading_loop_is_eq24_with_alpha() -> None:
    a, b, J, L, kp, kd = 2.5, 23.0, 0.6, 0.2, 100.0, 10.0
    tf = heading_loop(a, b, J, L, kp, kd)
    by_hand = [J, 3.0 * b * L * L + 3.0 * a * L * kd, 3.0 * a * L * kp]
    assert np.allclose(np.sort_complex(tf.poles), np.sort_complex(np.roots(by_hand)))
    assert np.polyval(tf.num, 0.0) / np.polyval(tf.den, 0.0) == pytest.approx(1.0)
    # alpha is kept: the chapter's printed eq. 24 (alpha dropped) has other poles here.
    printed = [J, 3.0 * b * L * L + 3.0 * L * kd, 3.0 * L * kp]
    assert not np.allclose(np.sort_complex(tf.poles), np.sort_complex(np.roots(printed)))


# --- simulation and metrics -------------------------------------------------------------------


def test_chapter_gains_reach_the_step(exact_fit: MotorFit) -> None:
    chapter = ControlGains.chapter()
    pos = simulate_loop(exact_fit, chapter, "position", duration=300.0)
    assert abs(pos.y[-1] - 1.0) < 0.01 and np.all(pos.u <= DEFAULT.u_max)
    head = simulate_loop(exact_fit, chapter, "heading", duration=3.0)
    assert abs(head.y[-1] - 1.0) < 0.01 and np.max(head.u) == pytest.approx(chapter.w_max)


def test_simulation_matches_the_linear_loop(exact_fit: MotorFit) -> None:
    # A small step, no saturation, fast rate, no derivative filter: the discrete loop must
    # follow the continuous one with the node's input gain and derivative on the measurement.
    g = replace(ControlGains.chapter(), kp_xy=100.0, ki_xy=20.0, kd_xy=30.0, tau_xy=0.0)
    f = exact_fit
    r = simulate_loop(f, g, "position", step=0.01, duration=4.0, rate=2000.0)
    tf = position_loop(f.alpha, f.beta, f.m, g.kp_xy, g.ki_xy, g.kd_xy, gain=PROJECTED_GAIN)
    a = PROJECTED_GAIN * f.alpha
    den = tf.den / tf.den[0] * f.m  # scipy normalises the leading coefficient
    _, y = signal.step(signal.TransferFunction([a * g.kp_xy, a * g.ki_xy], den), T=r.t)
    assert np.max(np.abs(r.y / 0.01 - y)) < 0.005  # 6e-4 here; sqrt(3) alpha gives 0.03


def test_simulation_is_seeded_and_saturates(exact_fit: MotorFit) -> None:
    g = replace(ControlGains.chapter(), kp_xy=1000.0)
    a = simulate_loop(exact_fit, g, noise_sigma=0.01, seed=4, duration=2.0)
    b = simulate_loop(exact_fit, g, noise_sigma=0.01, seed=4, duration=2.0)
    c = simulate_loop(exact_fit, g, noise_sigma=0.01, seed=5, duration=2.0)
    assert np.array_equal(a.y, b.y) and not np.array_equal(a.y, c.y)
    assert np.max(a.u) == pytest.approx(DEFAULT.u_max)


def test_metrics_of_a_first_order_step() -> None:
    t = np.linspace(0.0, 10.0, 10001)
    y = 2.0 * (1.0 - np.exp(-t / 0.5))
    m = step_metrics(t, y, 2.0, u=np.full_like(t, 3.0))
    assert m.overshoot == 0.0
    assert m.rise_time == pytest.approx(0.5 * math.log(9.0), abs=1e-4)
    assert m.settling_time == pytest.approx(0.5 * math.log(50.0), abs=1e-4)
    assert m.noise_rms < 1e-6 and m.peak_voltage == 3.0 and m.voltage_rms == 3.0


def test_metrics_of_a_hand_made_overshoot() -> None:
    # 0 -> 1.2 over 1 s, back to 1 by 2 s, then flat: 20 % overshoot; the 2 % band
    # (|y - 1| <= 0.02) is entered at t = 2 - 0.02/0.2 = 1.9 s; 10-90 % rise 0.8/1.2 s.
    t = np.linspace(0.0, 5.0, 5001)
    y = np.interp(t, [0.0, 1.0, 2.0, 5.0], [0.0, 1.2, 1.0, 1.0])
    m = step_metrics(t, y)
    assert m.overshoot == pytest.approx(20.0)
    assert m.settling_time == pytest.approx(1.9, abs=1e-9)
    assert m.rise_time == pytest.approx(0.8 / 1.2, abs=1e-9)
    assert math.isnan(m.peak_voltage)
    assert step_metrics(t, y - 0.5).settling_time == math.inf  # never settles


def test_metrics_refuse_bad_signals() -> None:
    t = np.linspace(0.0, 1.0, 10)
    with pytest.raises(ValueError, match="finite"):
        step_metrics(t, np.full(10, np.nan))
    with pytest.raises(ValueError, match="equal lengths"):
        step_metrics(np.array([]), np.array([]))


# --- gain search and output -------------------------------------------------------------------


def test_search_beats_the_chapter_gains(result: CalibrationResult) -> None:
    bound = result.weights.max_overshoot
    for tuned, chapter in ((result.tuned_position, result.chapter_position),
                           (result.tuned_heading, result.chapter_heading)):
        assert tuned.overshoot <= bound
        assert tuned.settling_time <= chapter.settling_time
        assert tuned.peak_voltage <= result.settings.u_max
    assert result.cost["tuned position"] < result.cost["chapter position"]
    assert result.cost["tuned heading"] < result.cost["chapter heading"]
    assert result.chapter == ControlGains.chapter()
    # The reported metrics are those of the returned gains.
    again = evaluate_loop(result.fit, result.tuned, "position", result.settings)
    assert again == result.tuned_position


def test_parameter_file_round_trip(result: CalibrationResult, tmp_path: Path) -> None:
    path = write_parameter_file(result, tmp_path / "control.yaml", node="/robot1/control")
    doc = yaml.safe_load(path.read_text())
    assert list(doc) == ["/robot1/control"]
    params = doc["/robot1/control"]["ros__parameters"]
    assert tuple(params) == PARAMETER_NAMES == (
        "position.kp", "position.ki", "position.kd", "heading.kp", "heading.kd",
        "robot.alpha", "robot.beta", "robot.m", "robot.J")
    assert all(type(v) is float for v in params.values())
    assert params["position.kp"] == result.tuned.kp_xy
    assert params["heading.kd"] == result.tuned.kd_theta
    assert params["robot.J"] == result.fit.J
    default = yaml.safe_load(write_parameter_file(result, tmp_path / "all.yaml").read_text())
    assert list(default) == ["/**"]
    with pytest.raises(ValueError, match="node name"):
        write_parameter_file(result, tmp_path / "x.yaml", node=" ")


def test_plot_writes_a_png(result: CalibrationResult, tmp_path: Path) -> None:
    path = plot_step_responses(result, tmp_path / "fig7.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_summary_table_quotes_both_gain_sets(result: CalibrationResult) -> None:
    text = summary_table(result)
    assert "chapter" in text and "calibrated" in text
    assert f"{result.tuned.kp_xy:.4g}" in text and "settling time 2% [s]" in text
    assert "alpha = 2.5 N/V" in text
