"""Gain calibration from two step experiments (chapter section 4, eq. 18-24, Fig. 6-7).

Fig. 7's procedure, made repeatable:

1. **Experiments** (:func:`line_step`, :func:`rotation_step`) on any :class:`Plant`: the straight
   line of eq. 19 (wheel 1 off, ``U = (0, U, -U)``) and the pure rotation of eq. 22 (all three
   motors at ``U``), each recorded as a :class:`StepResponse`.
2. **Fit** (:func:`fit_step`, :func:`fit_motor`) of the closed-form ramp response of eq. 19/22 to
   each record, then the motor constants ``alpha``, ``beta`` and the robot's ``m``, ``J``.
3. **Closed loops** (:func:`position_loop`, :func:`heading_loop`): eq. 21 and eq. 24.
4. **Simulation** (:func:`simulate_loop`, :func:`evaluate_loop`) of the step response at the
   control rate, through the node's own :class:`~omni_control.pid.PID` / ``HeadingPD``, with the
   motor saturation and the additive Gaussian feedback noise of Fig. 6 and eq. 42-43.
5. **Search** (:func:`search_gains`) for gains minimising a documented cost, against the
   chapter's ``K_p = 1, K_I = 1, K_D = 10`` and ``k_p = 100, k_D = 10``.
6. **Output**: a ``ros__parameters`` YAML file (:func:`write_parameter_file`), a Fig. 7-like
   plot (:func:`plot_step_responses`) and a text table (:func:`summary_table`).

Units: SI and radians; voltages in V. Sign: with this project's drive directions the line step
moves the robot along ``-x`` of its body frame (see :mod:`omni_kinematics.dynamics`), so the
recorded distance is the projection on the *observed* direction of motion, which is positive
for ``U > 0`` whatever the convention.

Position gains are in the node's units (:class:`~omni_control.controller.ControlGains`): volts
of the field-frame vector ``V`` of eq. 26 per metre, projected on the wheels by eq. 27. On the
line of eq. 19 that projection puts ``U2 = -U3 = (sqrt(3)/2) V`` on two motors, so the force per
volt of ``V`` is ``1.5 alpha`` (:data:`PROJECTED_GAIN`), where eq. 19-21 count ``sqrt(3) alpha``
per volt of ``U2`` (:data:`LINE_GAIN`); a gain quoted in eq. 21's units is ``sqrt(3)/2`` times
the node's. Heading gains act on the voltage added to every motor (eq. 30) in both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal, NamedTuple, Protocol

import numpy as np
import yaml
from scipy import optimize, signal

from omni_control.controller import ControlGains
from omni_control.pid import PID, HeadingPD
from omni_kinematics.dynamics import OmniDynamics
from omni_kinematics.geometry import RobotParams
from omni_runtime.config import check_range

Kind = Literal["line", "rotation"]
Loop = Literal["position", "heading"]
_LOOPS: tuple[Loop, Loop] = ("position", "heading")

LINE_GAIN = math.sqrt(3.0)
"""Force per volt of ``U2`` on the line of eq. 19, in units of ``alpha``."""
PROJECTED_GAIN = 1.5
"""Force per volt of the eq. 26 vector ``V`` after the eq. 27 projection, in units of ``alpha``."""
_V_LIMIT = 2.0 / math.sqrt(3.0)
"""Largest ``|V|`` per volt of ``u_max`` on the eq. 19 line: the driven wheels get (sqrt 3/2) V."""
_MIN_SAMPLES = 8
_DEFAULT_U_MAX = RobotParams().u_max

# ---------------------------------------------------------------------------------------------
# 1. Experiments as data


def _in_range(owner: str, name: str, value: float, unit: str, lo_open: bool = True) -> float:
    """:func:`~omni_runtime.config.check_range` (> 0, or >= 0 if not ``lo_open``), with the unit."""
    try:
        return check_range(owner, name, value, lo_open=lo_open)
    except ValueError as e:
        raise ValueError(f"{e}, in {unit}") from None


def _nonzero(owner: str, name: str, value: float, unit: str) -> float:
    """``value`` as a float if finite and not 0, else ValueError in check_range's words."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not (math.isfinite(v) and v != 0.0):
        raise ValueError(f"{owner}.{name} = {value!r} is invalid: allowed a finite number other "
                         f"than 0, in {unit}")
    return v


@dataclass(frozen=True)
class StepResponse:
    """One open-loop step experiment from rest.

    ``t`` (s, strictly increasing, from 0 at the step) and ``x``: the distance travelled along
    the direction of motion (m, ``kind="line"``, eq. 19) or the unwrapped heading change (rad,
    ``kind="rotation"``, eq. 22); ``u`` is the step voltage (V) on the driven motors. Arrays are
    copied as float arrays; a record that is empty, too short, non-finite, of unequal lengths or
    not increasing in time raises ValueError.
    """

    t: np.ndarray
    x: np.ndarray
    u: float
    kind: Kind

    def __post_init__(self) -> None:
        owner = "StepResponse"
        if self.kind not in ("line", "rotation"):
            raise ValueError(f"{owner}: kind = {self.kind!r}; 'line' or 'rotation' is accepted")
        t = np.array(self.t, dtype=float).ravel()
        x = np.array(self.x, dtype=float).ravel()
        if t.size == 0 or x.size == 0:
            raise ValueError(f"{owner}: empty record (t has {t.size}, x has {x.size} samples); "
                             f"at least {_MIN_SAMPLES} samples are needed")
        if t.size != x.size:
            raise ValueError(f"{owner}: t has {t.size} samples but x has {x.size}; they must "
                             "be equal")
        if t.size < _MIN_SAMPLES:
            raise ValueError(f"{owner}: only {t.size} samples; at least {_MIN_SAMPLES} are needed")
        for name, a in (("t", t), ("x", x)):
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise ValueError(f"{owner}: {name} has {bad.size} non-finite value(s) (NaN or "
                                 f"inf), first at index {bad[0]}; drop or repair those samples")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError(f"{owner}: t must be strictly increasing (s)")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", _nonzero(owner, "u", self.u, "V"))


class Plant(Protocol):
    """Something that can be driven with three constant motor voltages from rest."""

    def run(self, u: tuple[float, float, float], duration: float,
            dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Hold ``u`` (V, wheels 1-3) for ``duration`` s from rest; return the sample times (s,
        shape (N,)) and the measured field-frame poses ``(x, y, theta)`` (m, m, rad; (N, 3)),
        sampled every ``dt`` s from the start."""
        ...


class DynamicsPlant:
    """:class:`Plant` on :class:`~omni_kinematics.dynamics.OmniDynamics` (eq. 15).

    Each :meth:`run` starts at rest at the field origin; ``noise_sigma`` (m, m, rad) adds
    Gaussian measurement noise to the returned poses, from a generator seeded with ``seed``.
    """

    def __init__(self, params: RobotParams, noise_sigma: Sequence[float] = (0.0, 0.0, 0.0),
                 seed: int = 0) -> None:
        sig = np.array(noise_sigma, dtype=float).ravel()
        if sig.shape != (3,) or not np.all(np.isfinite(sig)) or np.any(sig < 0.0):
            raise ValueError(f"DynamicsPlant: noise_sigma = {noise_sigma!r}; three finite "
                             "values >= 0 (m, m, rad) are needed")
        self.params = params
        self.noise_sigma = sig
        self._rng = np.random.default_rng(seed)

    def run(self, u: tuple[float, float, float], duration: float,
            dt: float) -> tuple[np.ndarray, np.ndarray]:
        duration = _in_range("DynamicsPlant.run", "duration", duration, "s")
        dt = _in_range("DynamicsPlant.run", "dt", dt, "s")
        n = round(duration / dt)
        if n < 1:
            raise ValueError(f"DynamicsPlant.run: dt = {dt} s exceeds duration = {duration} s")
        sim = OmniDynamics(self.params)
        poses = np.empty((n + 1, 3))
        poses[0] = sim.state[:3]
        for k in range(1, n + 1):
            sim.step(u, dt)
            poses[k] = sim.state[:3]
        poses += self._rng.standard_normal(poses.shape) * self.noise_sigma
        return np.arange(n + 1) * dt, poses


def _run(plant: Plant, u: tuple[float, float, float], duration: float,
         dt: float) -> tuple[np.ndarray, np.ndarray]:
    duration = _in_range("step experiment", "duration", duration, "s")
    dt = _in_range("step experiment", "dt", dt, "s")
    t, poses = plant.run(u, duration, dt)
    t = np.asarray(t, dtype=float).ravel()
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 2 or poses.shape != (t.size, 3):
        raise ValueError(f"plant {type(plant).__name__}.run returned poses of shape {poses.shape} "
                         f"for {t.size} times; (N, 3) field poses (x, y, theta) are needed")
    return t - (t[0] if t.size else 0.0), poses


def line_step(plant: Plant, u: float, duration: float, dt: float = 0.01) -> StepResponse:
    """Drive the straight line of eq. 19, ``U = (0, U, -U)``, and record the distance.

    The distance is the displacement projected on the principal direction of the recorded
    positions (oriented along the final displacement), so a small heading drift or a mirrored
    wheel convention does not bias it. ``u`` must stay within the plant's voltage limit.
    """
    u = _nonzero("line_step", "u", u, "V")
    t, poses = _run(plant, (0.0, u, -u), duration, dt)
    if poses.size and not np.all(np.isfinite(poses)):
        raise ValueError("line_step: the plant returned non-finite poses")
    d = poses[:, :2] - poses[0, :2]
    if d.shape[0] < 2 or not np.any(d):
        raise ValueError("line_step: the robot did not move; check the plant, u and duration")
    direction = np.linalg.svd(d, full_matrices=False)[2][0]
    if direction @ d[-1] < 0.0:
        direction = -direction
    return StepResponse(t, d @ direction, u, "line")


def rotation_step(plant: Plant, u: float, duration: float, dt: float = 0.01) -> StepResponse:
    """Drive the pure rotation of eq. 22, ``U = (U, U, U)``, and record the unwrapped heading.

    The sampling must be fast enough that the heading changes by less than pi per sample.
    """
    u = _nonzero("rotation_step", "u", u, "V")
    t, poses = _run(plant, (u, u, u), duration, dt)
    if poses.size and not np.all(np.isfinite(poses)):
        raise ValueError("rotation_step: the plant returned non-finite poses")
    th = np.unwrap(poses[:, 2])
    return StepResponse(t, th - th[0] if th.size else th, u, "rotation")


# ---------------------------------------------------------------------------------------------
# 2. Fitting


def ramp_response(t: np.ndarray, rate: float, tau: float) -> np.ndarray:
    """Closed form of eq. 19 and eq. 22 from rest: ``x(t) = rate (t - tau (1 - exp(-t/tau)))``.

    ``rate`` is the final speed (m/s or rad/s) and ``tau`` the time constant (s).
    """
    t = np.asarray(t, dtype=float)
    return rate * (t + tau * np.expm1(-t / tau))


def line_constants(alpha: float, beta: float, m: float, u: float) -> tuple[float, float]:
    """``(v_inf, tau)`` of eq. 19: ``v_inf = 2 sqrt(3) alpha U / (3 beta)``,
    ``tau = 2 m / (3 beta)``."""
    return 2.0 * LINE_GAIN * alpha * u / (3.0 * beta), 2.0 * m / (3.0 * beta)


def rotation_constants(alpha: float, beta: float, J: float, L: float,
                       u: float) -> tuple[float, float]:
    """``(w_inf, tau_r)`` of eq. 22 with alpha kept: ``w_inf = alpha U/(beta L)``,
    ``tau_r = J / (3 beta L^2)``."""
    return alpha * u / (beta * L), J / (3.0 * beta * L * L)


@dataclass(frozen=True)
class StepFit:
    """:func:`ramp_response` fitted to one :class:`StepResponse`.

    ``rate`` (m/s or rad/s), ``tau`` (s), ``offset`` (the fitted value at t = 0, absorbing the
    noise of the first sample), ``rms`` (residual RMS, m or rad), ``u`` (V), ``kind``.
    """

    rate: float
    tau: float
    offset: float
    rms: float
    u: float
    kind: Kind


def _noise_scale(x: np.ndarray) -> float:
    """Robust estimate of white measurement noise: MAD of second differences / sqrt(6)."""
    d2 = np.diff(x, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def fit_step(response: StepResponse) -> StepFit:
    """Least-squares fit of ``x0 + rate (t - tau (1 - exp(-t/tau)))`` (eq. 19 / eq. 22).

    Start: the line through the last third of the record, ``x ~ rate (t - tau)``. Then a plain
    least-squares fit, refined with a soft-L1 loss scaled to the estimated noise (so a few
    outliers, e.g. vision jumps, do not pull the fit). Raises ValueError if the record shows no
    motion in the direction of ``u`` or is too short to show the time constant.
    """
    t, x = response.t, response.x
    span = float(t[-1] - t[0])
    tail = t >= t[0] + 2.0 * span / 3.0
    if np.count_nonzero(tail) < 2:
        tail = np.ones_like(t, dtype=bool)
    slope, intercept = np.polyfit(t[tail], x[tail], 1)
    what = "distance" if response.kind == "line" else "heading"
    if not slope * response.u > 0.0:
        raise ValueError(f"fit_step: the {response.kind} step's {what} does not grow in the "
                         f"direction of u = {response.u} V (final speed {slope:.3g}); check the "
                         "plant, the voltage sign and the motor wiring")
    tau0 = min(max(-intercept / slope, span / 50.0), span)
    scale = max(float(np.max(np.abs(x))), 1e-12)

    def residual(p: np.ndarray) -> np.ndarray:
        return (p[2] + ramp_response(t, p[0], p[1]) - x) / scale

    lo = [-np.inf, 1e-6 * span, -np.inf]
    hi = [np.inf, np.inf, np.inf]
    tol = {"xtol": 1e-14, "ftol": 1e-14, "gtol": 1e-14}
    sol = optimize.least_squares(residual, [slope, tau0, 0.0], bounds=(lo, hi), x_scale="jac",
                                 **tol)
    sigma = _noise_scale(x) / scale
    if sigma > 1e-9:
        sol = optimize.least_squares(residual, sol.x, bounds=(lo, hi), loss="soft_l1",
                                     f_scale=2.5 * sigma, x_scale="jac", **tol)
    rate, tau, offset = (float(v) for v in sol.x)
    if not (math.isfinite(tau) and tau < span):
        raise ValueError(f"fit_step: the {response.kind} step's time constant ({tau:.3g} s) is "
                         f"not shorter than the record ({span:.3g} s); record at least 3 time "
                         "constants")
    rms = float(np.sqrt(np.mean((offset + ramp_response(t, rate, tau) - x) ** 2)))
    return StepFit(rate, tau, offset, rms, response.u, response.kind)


@dataclass(frozen=True)
class MotorFit:
    """Motor constants and mass properties identified from a line and a rotation step.

    ``alpha`` (N/V), ``beta`` (N s/m), ``m`` (kg), ``J`` (kg m^2), ``L`` (m, given); ``known``
    names the quantity that was supplied; ``line`` and ``rotation`` hold the fitted
    ``v_inf, tau`` and ``w_inf, tau_r`` with their residual RMS. ``consistency`` is
    ``(alpha/beta from the rotation) / (alpha/beta from the line) - 1``: both experiments
    measure the same ratio, so a few per cent or more points at a wrong ``L``, wheel slip or
    voltage limits.
    """

    alpha: float
    beta: float
    m: float
    J: float
    L: float
    known: Literal["m", "J", "alpha"]
    line: StepFit
    rotation: StepFit
    consistency: float

    def robot_params(self, base: RobotParams | None = None) -> RobotParams:
        """``base`` (default :class:`RobotParams`) with the fitted alpha, beta, m, J and L."""
        return replace(base or RobotParams(), alpha=self.alpha, beta=self.beta, m=self.m,
                       J=self.J, L=self.L)


def fit_motor(line: StepResponse, rotation: StepResponse, L: float, m: float | None = None,
              J: float | None = None, alpha: float | None = None) -> MotorFit:
    """Identify ``alpha, beta, m, J`` from a line step (eq. 19) and a rotation step (eq. 22).

    Identifiability: a kinematic step response fixes only ratios. The line gives
    ``tau = 2 m / (3 beta)`` and ``v_inf / U = 2 sqrt(3) alpha / (3 beta)``, i.e. ``alpha/m`` and
    ``beta/m``; the rotation gives ``tau_r = J / (3 beta L^2)`` and ``w_inf / U = alpha/(beta L)``,
    i.e. ``alpha/J`` and ``beta L^2 / J``. Scaling alpha, beta, m and J by one factor leaves both
    responses unchanged, so exactly one absolute quantity must be supplied:

    * ``m`` (weigh the robot): ``beta = 2 m / (3 tau)``, ``alpha = sqrt(3) beta v_inf / (2 U)``
      from the line, ``J = 3 beta L^2 tau_r`` from the rotation;
    * ``alpha`` (motor catalogue): ``beta = 2 sqrt(3) alpha U / (3 v_inf)``,
      ``m = 3 beta tau / 2`` from the line, ``J`` as above;
    * ``J``: ``beta = J / (3 L^2 tau_r)``, ``alpha = beta L w_inf / U`` from the rotation,
      ``m`` from the line.

    ``L`` (m) is the wheel distance from the centre. Raises ValueError when none or more than one
    of ``m``, ``J``, ``alpha`` is given, or when a value is not a finite number > 0.
    """
    if line.kind != "line" or rotation.kind != "rotation":
        raise ValueError(f"fit_motor: got a {line.kind!r} and a {rotation.kind!r} response; a "
                         "'line' (line_step) and a 'rotation' (rotation_step) are needed")
    L = _in_range("fit_motor", "L", L, "m")
    given = {k: v for k, v in (("m", m), ("J", J), ("alpha", alpha)) if v is not None}
    if len(given) != 1:
        what = "none" if not given else " and ".join(given)
        raise ValueError(f"fit_motor: step responses fix only alpha/m, beta/m, alpha/J and "
                         f"beta L^2/J, so exactly one absolute value is needed, got {what}: "
                         "supply m (robot mass, kg) or alpha (motor force per volt, N/V, from "
                         "the motor catalogue) or J (moment of inertia, kg m^2)")
    (name, value), = given.items()
    known: Literal["m", "J", "alpha"] = "m" if name == "m" else "J" if name == "J" else "alpha"
    unit = {"m": "kg", "J": "kg m^2", "alpha": "N/V"}[known]
    value = _in_range("fit_motor", known, value, unit)
    lf, rf = fit_step(line), fit_step(rotation)
    if known == "m":
        m_ = value
        beta = 2.0 * m_ / (3.0 * lf.tau)
        alpha_ = LINE_GAIN * beta * lf.rate / (2.0 * lf.u)
        J_ = 3.0 * beta * L * L * rf.tau
    elif known == "alpha":
        alpha_ = value
        beta = 2.0 * LINE_GAIN * alpha_ * lf.u / (3.0 * lf.rate)
        m_ = 1.5 * beta * lf.tau
        J_ = 3.0 * beta * L * L * rf.tau
    else:
        J_ = value
        beta = J_ / (3.0 * L * L * rf.tau)
        alpha_ = beta * L * rf.rate / rf.u
        m_ = 1.5 * beta * lf.tau
    ratio_line = LINE_GAIN * lf.rate / (2.0 * lf.u)
    ratio_rot = rf.rate * L / rf.u
    return MotorFit(alpha_, beta, m_, J_, L, known, lf, rf, ratio_rot / ratio_line - 1.0)


# ---------------------------------------------------------------------------------------------
# 3. Closed loops


def position_loop(alpha: float, beta: float, m: float, kp: float, ki: float, kd: float, *,
                  gain: float = LINE_GAIN) -> signal.TransferFunction:
    """Eq. 21, the position loop closed through the PID of eq. 18 (unity feedback)::

                      g alpha (k_D s^2 + k_P s + k_I)
        H(s) = ---------------------------------------------------------
               m s^3 + (3 beta/2 + g alpha k_D) s^2 + g alpha k_P s + g alpha k_I

    with ``g = sqrt(3)`` (:data:`LINE_GAIN`, as printed: gains per volt of ``U2``). Pass
    ``gain=PROJECTED_GAIN`` for the node's gains (per volt of the eq. 26 vector ``V``).

    Check of the printed eq. 21: with ``H_P = g alpha / (m s^2 + 3 beta s / 2)`` (eq. 20) and
    ``H_PID = (k_D s^2 + k_P s + k_I) / s``, ``H_PID H_P / (1 + H_PID H_P)`` multiplies out to
    exactly the expression above, ``sqrt(3) alpha k_D`` in the ``s^2`` term included, so eq. 21
    is right. It assumes the derivative acts on the error; the node's PID differentiates the
    measurement (no derivative kick), which keeps the denominator and changes the numerator to
    ``g alpha (k_P s + k_I)``.
    """
    a = gain * alpha
    return signal.TransferFunction([a * kd, a * kp, a * ki],
                                   [m, 1.5 * beta + a * kd, a * kp, a * ki])


def heading_loop(alpha: float, beta: float, J: float, L: float, kp: float,
                 kd: float) -> signal.TransferFunction:
    """Eq. 24 with alpha kept, the heading loop closed through the PD of eq. 29::

                       3 alpha L (k_p + k_D s)
        H(s) = -----------------------------------------------
               J s^2 + (3 beta L^2 + 3 alpha L k_D) s + 3 alpha L k_p

    Departure: the chapter's eq. 22-24 print ``3 L U1`` for the torque, dropping the motor
    constant; eq. 15 gives ``3 alpha L U1`` (see :mod:`omni_kinematics.dynamics`), so alpha is
    kept. With derivative on the measurement (the node's PD) the numerator is ``3 alpha L k_p``.
    """
    a = 3.0 * alpha * L
    return signal.TransferFunction([a * kd, a * kp], [J, 3.0 * beta * L * L + a * kd, a * kp])


# ---------------------------------------------------------------------------------------------
# 4. Simulated closed-loop step responses


class LoopResponse(NamedTuple):
    """A simulated step: times ``t`` (s), true output ``y`` (m or rad, not the noisy feedback)
    and the largest motor voltage magnitude ``u`` at each control step (V)."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray


def simulate_loop(fit: MotorFit, gains: ControlGains, loop: Loop = "position", *,
                  step: float = 1.0, duration: float = 10.0, rate: float = 100.0,
                  noise_sigma: float = 0.0, seed: int = 0,
                  u_max: float = _DEFAULT_U_MAX) -> LoopResponse:
    """Discrete-time step response of one decoupled loop at the control rate (Fig. 6).

    Plant (exact zero-order-hold discretisation of the fitted model):

    * ``"position"``: eq. 19, ``m x_dd + 3 beta x_dot / 2 = 1.5 alpha V``, with ``V`` the node's
      eq. 26 output (see the module docstring), limited so the two driven motors stay within
      ``u_max``: ``|V| <= 2 u_max / sqrt(3)``; the integral is frozen while limited, as the node
      does (:class:`~omni_control.controller.OmniController`);
    * ``"heading"``: eq. 22 with alpha kept, ``J th_dd + 3 beta L^2 th_dot = 3 alpha L w``, with
      ``|w| <= min(w_max, u_max)`` (the chapter's +-10 V).

    Controller: the node's :class:`~omni_control.pid.PID` / ``HeadingPD`` with ``gains``
    (``kp_xy, ki_xy, kd_xy, tau_xy`` or ``kp_theta, kd_theta, tau_theta, w_max``), run every
    ``1/rate`` s. Fig. 6's noise node: the fed-back output is ``y + n_k`` with ``n_k`` white
    Gaussian of standard deviation ``noise_sigma`` (m or rad; eq. 42-43 on one axis), drawn from
    a generator seeded with ``seed``. The step of height ``step`` is applied at t = 0.
    """
    owner = "simulate_loop"
    if loop not in ("position", "heading"):
        raise ValueError(f"{owner}: loop = {loop!r}; 'position' or 'heading' is accepted")
    step = _nonzero(owner, "step", step, "m or rad")
    duration = _in_range(owner, "duration", duration, "s")
    rate = _in_range(owner, "rate", rate, "Hz")
    u_max = _in_range(owner, "u_max", u_max, "V")
    noise_sigma = _in_range(owner, "noise_sigma", noise_sigma, "m or rad", lo_open=False)
    h = 1.0 / rate
    n = max(1, round(duration * rate)) + 1
    noise = (np.random.default_rng(seed).standard_normal(n) * noise_sigma).tolist()
    if loop == "position":
        a, b = 1.5 * fit.beta / fit.m, PROJECTED_GAIN * fit.alpha / fit.m
        lim, to_motor = _V_LIMIT * u_max, 1.0 / _V_LIMIT
        ctrl: PID = PID(gains.kp_xy, gains.ki_xy, gains.kd_xy, tau=gains.tau_xy, i_limit=u_max)
    else:
        a = 3.0 * fit.beta * fit.L * fit.L / fit.J
        b = 3.0 * fit.alpha * fit.L / fit.J
        lim, to_motor = min(gains.w_max, u_max), 1.0
        ctrl = HeadingPD(gains.kp_theta, gains.kd_theta, tau=gains.tau_theta, limit=lim)
    e = math.exp(-a * h)
    c1 = -math.expm1(-a * h) / a  # (1 - e^{-ah}) / a
    c2 = (h - c1) / a
    y = v = 0.0
    ys, us = [0.0] * n, [0.0] * n
    sat = False
    for k in range(n):
        ys[k] = y
        u = ctrl.step(step, y + noise[k], h, 0.0, sat)
        sat = abs(u) > lim
        u = min(max(u, -lim), lim)
        us[k] = abs(u) * to_motor
        bu = b * u
        y += v * c1 + bu * c2
        v = v * e + bu * c1
    return LoopResponse(np.arange(n) * h, np.array(ys), np.array(us))


@dataclass(frozen=True)
class StepMetrics:
    """Step-response figures: ``overshoot`` (% of the step), ``rise_time`` (10-90 %, s),
    ``settling_time`` (last entry into the +-``band`` of the step, s; inf if it ends outside),
    ``noise_rms`` (RMS error over the final part of the record, m or rad), ``peak_voltage``
    (largest motor voltage magnitude, V) and ``voltage_rms`` (RMS motor voltage over the same
    final part, V: the chatter the feedback noise causes); the voltages are NaN if not given."""

    overshoot: float
    rise_time: float
    settling_time: float
    noise_rms: float
    peak_voltage: float
    voltage_rms: float = math.nan


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time ``y`` reaches ``level`` (linear interpolation), inf if it never does."""
    above = np.flatnonzero(y >= level)
    if above.size == 0:
        return math.inf
    i = int(above[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - y[i - 1]) * (t[i] - t[i - 1]) / (y[i] - y[i - 1]))


def step_metrics(t: np.ndarray, y: np.ndarray, target: float = 1.0, u: np.ndarray | None = None,
                 *, band: float = 0.02, steady_fraction: float = 0.25) -> StepMetrics:
    """Figures of a step response ``y(t)`` from 0 to ``target`` (see :class:`StepMetrics`).

    Overshoot is ``max(0, max(y/target) - 1)`` in %. Rise and settling times are measured from
    ``t[0]`` and interpolated between samples. ``noise_rms`` is the RMS of ``y - target`` over
    the last ``steady_fraction`` of the record's duration.
    """
    owner = "step_metrics"
    t = np.asarray(t, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if t.size < 2 or t.size != y.size:
        raise ValueError(f"{owner}: t ({t.size}) and y ({y.size}) need equal lengths >= 2")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError(f"{owner}: t and y must be finite (no NaN or inf)")
    target = _nonzero(owner, "target", target, "m or rad")
    if not 0.0 < steady_fraction <= 1.0:
        raise ValueError(f"{owner}: steady_fraction = {steady_fraction!r}; (0, 1] is accepted")
    r = y / target  # normalised: the step goes from 0 to 1
    t0 = float(t[0])
    overshoot = max(0.0, float(np.max(r)) - 1.0) * 100.0
    rise = _crossing(t, r, 0.9) - _crossing(t, r, 0.1)
    err = np.abs(r - 1.0)
    outside = np.flatnonzero(err > band)
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == t.size - 1:
        settle = math.inf
    else:
        i = int(outside[-1])
        frac = (err[i] - band) / (err[i] - err[i + 1])
        settle = float(t[i] + frac * (t[i + 1] - t[i])) - t0
    steady = t >= t[-1] - steady_fraction * (t[-1] - t0)
    rms = float(np.sqrt(np.mean((y[steady] - target) ** 2)))
    if u is None:
        return StepMetrics(overshoot, rise, settle, rms, math.nan)
    u = np.asarray(u, dtype=float).ravel()
    if u.size != t.size or not np.all(np.isfinite(u)):
        raise ValueError(f"{owner}: u has {u.size} samples for {t.size} times or is not finite; "
                         "one finite voltage per sample is needed")
    return StepMetrics(overshoot, rise, settle, rms, float(np.max(np.abs(u))),
                       float(np.sqrt(np.mean(u[steady] ** 2))))


@dataclass(frozen=True)
class LoopSettings:
    """How the closed loops are simulated and scored (defaults: Fig. 7's unit steps, 100 Hz,
    1 cm / 0.01 rad feedback noise as in ``bench/bench_control.py``, the chapter's 24 V motors).

    ``window_*`` (s) is the record scored by the search (a candidate that has not settled by its
    end is rejected); reported metrics extend the record, doubling it up to ``max_duration``,
    until the noise-free response settles.
    """

    rate: float = 100.0
    u_max: float = _DEFAULT_U_MAX
    step_position: float = 1.0
    step_heading: float = 1.0
    sigma_position: float = 0.01
    sigma_heading: float = 0.01
    seed: int = 0
    window_position: float = 10.0
    window_heading: float = 3.0
    max_duration: float = 640.0

    def __post_init__(self) -> None:
        units = {"rate": "Hz", "u_max": "V", "window_position": "s", "window_heading": "s",
                 "max_duration": "s"}
        for name, unit in units.items():
            _in_range("LoopSettings", name, getattr(self, name), unit)
        for name in ("step_position", "step_heading"):
            _nonzero("LoopSettings", name, getattr(self, name), "m or rad")
        for name in ("sigma_position", "sigma_heading"):
            _in_range("LoopSettings", name, getattr(self, name), "m or rad", lo_open=False)

    def of(self, loop: Loop) -> tuple[float, float, float]:
        """``(step, sigma, window)`` of one loop."""
        if loop == "position":
            return self.step_position, self.sigma_position, self.window_position
        return self.step_heading, self.sigma_heading, self.window_heading


def _scored(fit: MotorFit, gains: ControlGains, loop: Loop, s: LoopSettings, duration: float,
            noisy: bool = True) -> StepMetrics:
    """Metrics at one record length: transient figures from the noise-free response (the mean
    behaviour), ``noise_rms`` and ``peak_voltage`` from the same step under feedback noise."""
    step, sigma, _ = s.of(loop)
    runs = [simulate_loop(fit, gains, loop, step=step, duration=duration, rate=s.rate,
                          noise_sigma=noise, seed=s.seed, u_max=s.u_max)
            for noise in ((0.0, sigma) if noisy else (0.0,))]
    m = step_metrics(runs[0].t, runs[0].y, step, runs[0].u)
    if not noisy:
        return m
    n = step_metrics(runs[1].t, runs[1].y, step, runs[1].u)
    return replace(m, noise_rms=n.noise_rms, peak_voltage=n.peak_voltage,
                   voltage_rms=n.voltage_rms)


def evaluate_loop(fit: MotorFit, gains: ControlGains, loop: Loop,
                  settings: LoopSettings | None = None) -> StepMetrics:
    """:class:`StepMetrics` of one loop, the record grown until the noise-free step settles.

    Transient figures (overshoot, rise, settling) come from the noise-free response; the noise
    RMS and voltage RMS (over the last quarter of the record) and the peak voltage from the same
    step with the feedback noise of ``settings``.
    """
    s = settings or LoopSettings()
    duration = s.of(loop)[2]
    while True:
        m = _scored(fit, gains, loop, s, duration, noisy=False)
        if math.isfinite(m.settling_time) or duration >= s.max_duration:
            break
        duration = min(2.0 * duration, s.max_duration)
    return _scored(fit, gains, loop, s, duration)


# ---------------------------------------------------------------------------------------------
# 5. Gain search


@dataclass(frozen=True)
class CostWeights:
    """Search cost, in s::

        settling_time + overshoot * overshoot_pct + noise * noise_rms / sigma
                      + voltage * voltage_rms / u_max

    ``overshoot`` is in s per % of the step, ``noise`` in s per unit of noise gain (steady-state
    RMS error over the feedback noise's sigma), ``voltage`` in s per unit of steady-state RMS
    motor voltage over ``u_max``: a large derivative gain turns the feedback noise into motor
    chatter that heats the motors and takes the voltage headroom the other loop needs, while the
    robot's mass hides it from the position error. A candidate with more than
    ``max_overshoot`` % or that has not settled within the search window is rejected
    (cost >= 1000).
    """

    overshoot: float = 0.05
    noise: float = 1.0
    voltage: float = 1.0
    max_overshoot: float = 5.0


def loop_cost(m: StepMetrics, sigma: float, u_max: float, weights: CostWeights) -> float:
    """The documented cost of :class:`CostWeights` for one set of metrics (NaN voltage: 0)."""
    if m.overshoot > weights.max_overshoot or not math.isfinite(m.settling_time):
        return 1000.0 + m.overshoot
    noise_gain = m.noise_rms / sigma if sigma > 0.0 else 0.0
    chatter = m.voltage_rms / u_max if math.isfinite(m.voltage_rms) else 0.0
    return (m.settling_time + weights.overshoot * m.overshoot + weights.noise * noise_gain
            + weights.voltage * chatter)


@dataclass(frozen=True)
class CalibrationResult:
    """Fitted model, chapter and tuned gains, and their metrics side by side.

    ``chapter`` and ``tuned`` are :class:`ControlGains` (the tuned ones are ``chapter`` with the
    five PID/PD gains replaced); ``*_position`` / ``*_heading`` their :class:`StepMetrics` from
    :func:`evaluate_loop`; ``cost`` maps ``"chapter position"`` etc. to :func:`loop_cost`.
    """

    fit: MotorFit
    chapter: ControlGains
    tuned: ControlGains
    chapter_position: StepMetrics
    chapter_heading: StepMetrics
    tuned_position: StepMetrics
    tuned_heading: StepMetrics
    settings: LoopSettings
    weights: CostWeights
    cost: dict[str, float] = field(default_factory=dict)


_POSITION_NAMES = ("kp_xy", "ki_xy", "kd_xy")
_HEADING_NAMES = ("kp_theta", "kd_theta")
_GRIDS: dict[Loop, tuple[np.ndarray, ...]] = {
    "position": (np.logspace(0.0, 3.0, 7), np.logspace(-1.0, 2.5, 6), np.logspace(0.0, 2.5, 6)),
    "heading": (np.logspace(0.0, 3.0, 8), np.logspace(-1.5, 1.5, 8)),
}


def _search(fit: MotorFit, base: ControlGains, loop: Loop, s: LoopSettings,
            weights: CostWeights, max_evals: int) -> ControlGains:
    names = _POSITION_NAMES if loop == "position" else _HEADING_NAMES
    _, sigma, window = s.of(loop)

    def gains_of(log_k: np.ndarray) -> ControlGains:
        return replace(base, **{n: float(math.exp(v)) for n, v in zip(names, log_k, strict=True)})

    lo = np.array([math.log(g[0]) for g in _GRIDS[loop]])
    hi = np.array([math.log(g[-1]) for g in _GRIDS[loop]])

    def cost(log_k: np.ndarray) -> float:
        if np.any(log_k < lo) or np.any(log_k > hi):  # the search box is the grid's
            return 2000.0
        g = gains_of(log_k)
        clean = loop_cost(_scored(fit, g, loop, s, window, noisy=False), sigma, s.u_max, weights)
        if clean >= 1000.0:  # rejected: no need for the noisy run
            return clean
        return loop_cost(_scored(fit, g, loop, s, window), sigma, s.u_max, weights)

    grid = np.meshgrid(*(np.log(g) for g in _GRIDS[loop]), indexing="ij")
    points = np.stack([g.ravel() for g in grid], axis=1)
    costs = [cost(p) for p in points]
    start = points[int(np.argmin(costs))]
    step = 0.5 * math.log(_GRIDS[loop][0][1] / _GRIDS[loop][0][0])  # half a grid step
    simplex = np.vstack([start] + [start + step * np.eye(len(names))[i] for i in range(len(names))])
    res = optimize.minimize(cost, start, method="Nelder-Mead",
                            options={"initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-4,
                                     "maxfev": max_evals})
    best = res.x if res.fun <= min(costs) else start
    return gains_of(best)


def search_gains(fit: MotorFit, *, base: ControlGains | None = None,
                 settings: LoopSettings | None = None, weights: CostWeights | None = None,
                 max_evals: int = 150) -> CalibrationResult:
    """Tune position ``(kp, ki, kd)`` and heading ``(kp, kd)`` on the fitted model.

    For each loop, the cost of :class:`CostWeights` (settling time + weighted overshoot +
    weighted noise gain + weighted voltage chatter, overshoot bounded by ``max_overshoot``) is
    evaluated with
    :func:`simulate_loop` over ``settings.window_*``, so the voltage saturation is part of the
    search and gains that only work in the linear region lose. Search: a coarse log grid
    (position ``kp`` 1-1000 V/m, ``ki`` 0.1-316 V/(m s), ``kd`` 1-316 V s/m; heading ``kp``
    1-1000 V/rad, ``kd`` 0.03-30 V s/rad), then Nelder-Mead in log-gains from the best grid
    point (at most ``max_evals`` evaluations), confined to the same box. The decoupled model has
    no friction or load, so nothing rewards the integral: ``ki`` tends to the box's lower edge,
    which keeps a small integral for the real robot's friction. The noise is seeded
    (``settings.seed``) and the same for every candidate, so the result is deterministic.
    ``base`` (default the chapter's :class:`ControlGains`) supplies the derivative filters and
    ``w_max``.
    """
    chapter = base or ControlGains.chapter()
    s = settings or LoopSettings()
    w = weights or CostWeights()
    pos = _search(fit, chapter, "position", s, w, max_evals)
    head = _search(fit, chapter, "heading", s, w, max_evals)
    tuned = replace(chapter, **{n: getattr(pos, n) for n in _POSITION_NAMES},
                    **{n: getattr(head, n) for n in _HEADING_NAMES})
    metrics = {(who, loop): evaluate_loop(fit, g, loop, s)
               for who, g in (("chapter", chapter), ("tuned", tuned))
               for loop in _LOOPS}
    cost = {f"{who} {loop}": loop_cost(m, s.of(loop)[1], s.u_max, w)
            for (who, loop), m in metrics.items()}
    return CalibrationResult(fit, chapter, tuned, metrics["chapter", "position"],
                             metrics["chapter", "heading"], metrics["tuned", "position"],
                             metrics["tuned", "heading"], s, w, cost)


# ---------------------------------------------------------------------------------------------
# 6. Output

PARAMETER_NAMES = ("position.kp", "position.ki", "position.kd", "heading.kp", "heading.kd",
                   "robot.alpha", "robot.beta", "robot.m", "robot.J")
"""The parameters the control node declares, in the order they are written."""


def parameters(result: CalibrationResult) -> dict[str, float]:
    """The tuned gains (node units) and fitted model under :data:`PARAMETER_NAMES`."""
    g, f = result.tuned, result.fit
    values = (g.kp_xy, g.ki_xy, g.kd_xy, g.kp_theta, g.kd_theta, f.alpha, f.beta, f.m, f.J)
    return {n: float(v) for n, v in zip(PARAMETER_NAMES, values, strict=True)}


def write_parameter_file(result: CalibrationResult, path: str | Path, node: str = "/**") -> Path:
    """Write ``{node: {"ros__parameters": {"position.kp": ..., ...}}}`` as YAML; return the path.

    Names and order as :data:`PARAMETER_NAMES`, all floats. ``node`` is the node name the file
    applies to (``/**``: every node).
    """
    if not isinstance(node, str) or not node.strip():
        raise ValueError(f"write_parameter_file: node = {node!r}; a node name such as '/**' or "
                         "'/robot1/control' is needed")
    path = Path(path)
    doc = {node: {"ros__parameters": parameters(result)}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=False))
    return path


def _pair(result: CalibrationResult, loop: Loop) -> tuple[StepMetrics, StepMetrics]:
    """(chapter, tuned) metrics of one loop."""
    if loop == "position":
        return result.chapter_position, result.tuned_position
    return result.chapter_heading, result.tuned_heading


def _plot_window(result: CalibrationResult, loop: Loop) -> float:
    window = result.settings.of(loop)[2]
    times = [m.settling_time for m in _pair(result, loop) if math.isfinite(m.settling_time)]
    return min(max([window, *(1.25 * t for t in times)]), result.settings.max_duration)


def plot_step_responses(result: CalibrationResult, path: str | Path) -> Path:
    """Save a PNG like Fig. 7: (a) position step under feedback noise for the chapter's and the
    tuned gains with the noisy reference (the step plus the noise of eq. 42-43, what the
    feedback sees at rest), (b) heading step for both. Returns the path."""
    from matplotlib.figure import Figure  # no pyplot: no global figure state, Agg canvas

    s = result.settings
    fig = Figure(figsize=(12, 4.5))
    axes = fig.subplots(1, 2)
    units = {"position": ("position x", "m"), "heading": ("heading θ", "rad")}
    for ax, loop, tag in zip(axes, _LOOPS, ("a", "b"), strict=True):
        step, sigma, _ = s.of(loop)
        duration = _plot_window(result, loop)
        noise = np.random.default_rng(s.seed).standard_normal(round(duration * s.rate) + 1)
        t_ref = np.arange(noise.size) / s.rate
        responses: list[tuple[LoopResponse, str]] = []
        ax.plot(t_ref, step + sigma * noise, ":", color="0.6", lw=0.8,
                label=f"step + noise (σ = {sigma:g} {units[loop][1]})")
        for who, g, style in (("chapter", result.chapter, "--"), ("tuned", result.tuned, "-")):
            r = simulate_loop(result.fit, g, loop, step=step, duration=duration, rate=s.rate,
                              noise_sigma=sigma, seed=s.seed, u_max=s.u_max)
            gains = (f"Kp={g.kp_xy:.3g}, Ki={g.ki_xy:.3g}, Kd={g.kd_xy:.3g}" if loop == "position"
                     else f"kp={g.kp_theta:.3g}, kd={g.kd_theta:.3g}")
            ax.plot(r.t, r.y, style, lw=1.6, label=f"{who}: {gains}")
            responses.append((r, style))
        fast = min(m.settling_time for m in _pair(result, loop))
        inset = None
        if math.isfinite(fast) and 0.0 < 6.0 * fast < 0.25 * duration:  # zoom on the fast one
            inset = ax.inset_axes((0.45, 0.08, 0.52, 0.34))
            t_end = 3.0 * fast
            keep = t_ref <= t_end
            inset.plot(t_ref[keep], step + sigma * noise[keep], ":", color="0.6", lw=0.8)
            for r, style in responses:
                keep = r.t <= t_end
                inset.plot(r.t[keep], r.y[keep], style, lw=1.2)
            inset.set_xlim(0.0, t_end)
            inset.set_title(f"first {t_end:.2g} s", fontsize=8)
            inset.tick_params(labelsize=7)
            inset.grid(True, alpha=0.3)
        name, unit = units[loop]
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.set_title(f"({tag}) {loop} step, {s.rate:g} Hz, |u| ≤ {s.u_max:g} V")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right" if inset is None else "upper right", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110, format="png")
    return path


def summary_table(result: CalibrationResult) -> str:
    """Text table of the fitted model and the chapter's vs the calibrated gains with metrics."""
    f = result.fit
    lines = [
        f"Motor fit (known: {f.known}): alpha = {f.alpha:.4g} N/V, beta = {f.beta:.4g} N s/m, "
        f"m = {f.m:.4g} kg, J = {f.J:.4g} kg m^2, L = {f.L:.4g} m",
        f"  line: v_inf/U = {f.line.rate / f.line.u:.4g} m/(s V), tau = {f.line.tau:.4g} s, "
        f"rms = {f.line.rms:.2g} m; rotation: w_inf/U = {f.rotation.rate / f.rotation.u:.4g} "
        f"rad/(s V), tau_r = {f.rotation.tau:.4g} s, rms = {f.rotation.rms:.2g} rad; "
        f"alpha/beta consistency {100.0 * f.consistency:+.2f} %",
        "",
    ]
    c, t = result.chapter, result.tuned
    rows: list[tuple[str, str, str]] = [
        ("position Kp [V/m]", f"{c.kp_xy:.4g}", f"{t.kp_xy:.4g}"),
        ("position Ki [V/(m s)]", f"{c.ki_xy:.4g}", f"{t.ki_xy:.4g}"),
        ("position Kd [V s/m]", f"{c.kd_xy:.4g}", f"{t.kd_xy:.4g}"),
        ("heading kp [V/rad]", f"{c.kp_theta:.4g}", f"{t.kp_theta:.4g}"),
        ("heading kd [V s/rad]", f"{c.kd_theta:.4g}", f"{t.kd_theta:.4g}"),
    ]
    s = result.settings
    for loop, unit in zip(_LOOPS, ("m", "rad"), strict=True):
        pair = _pair(result, loop)
        step, sigma, _ = s.of(loop)
        rows.append((f"{loop} step {step:g} {unit}, noise σ {sigma:g} {unit}", "", ""))
        for label, attr, fmt in (("  overshoot [%]", "overshoot", "{:.2f}"),
                                 ("  rise time 10-90% [s]", "rise_time", "{:.3f}"),
                                 ("  settling time 2% [s]", "settling_time", "{:.3f}"),
                                 (f"  steady RMS error [{unit}]", "noise_rms", "{:.3g}"),
                                 ("  peak motor voltage [V]", "peak_voltage", "{:.3g}"),
                                 ("  steady RMS motor voltage [V]", "voltage_rms", "{:.3g}")):
            vals = [getattr(m, attr) for m in pair]
            cells = [fmt.format(v) if math.isfinite(v) else f"> {s.max_duration:g}"
                     if attr == "settling_time" else "-" for v in vals]
            rows.append((label, cells[0], cells[1]))
        rows.append(("  cost [s]", f"{result.cost.get(f'chapter {loop}', math.nan):.3f}",
                     f"{result.cost.get(f'tuned {loop}', math.nan):.3f}"))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len("chapter"), *(len(r[1]) for r in rows))
    w2 = max(len("calibrated"), *(len(r[2]) for r in rows))
    lines.append(f"{'':<{w0}}  {'chapter':>{w1}}  {'calibrated':>{w2}}")
    lines.extend(f"{a:<{w0}}  {b:>{w1}}  {c_:>{w2}}" for a, b, c_ in rows)
    w = result.weights
    lines.append(f"cost = settling + {w.overshoot:g} s/% x overshoot + {w.noise:g} s x RMS/σ + "
                 f"{w.voltage:g} s x RMS voltage/u_max; overshoot > {w.max_overshoot:g} % or "
                 "unsettled: >= 1000")
    return "\n".join(lines)
