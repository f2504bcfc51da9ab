"""Rigid-body dynamics of the three-wheeled omni robot (chapter section 3, eq. 12-17).

Momentum balance (eq. 12) with the motor model ``f_i = alpha U_i - beta V_i`` (eq. 14), where
``V_i`` is wheel i's ground speed along its drive direction, ``V = W S_dot`` (eq. 10). The printed
eq. 13 says ``+beta V``; eq. 14 and the physics (back-EMF opposes motion) need ``-beta V``, which
is used here.

Eq. 15 follows because the force matrix is ``P = W^T`` (eq. 16), so
``P f = alpha P U - beta W^T W S_dot`` and ``W^T W = diag(3/2, 3/2, 3 L^2)``: the x-y block is
``sum_i (R D_i)(R D_i)^T = 3/2 I`` and the cross terms vanish because ``sum_i R D_i = 0``.

Special cases (theta = 0, tangent drive directions of :mod:`omni_kinematics.geometry`):

* ``U = (0, U2, -U2)`` gives ``y_dd = theta_dd = 0`` and
  ``m x_dd + 3 beta x_dot / 2 = -sqrt(3) alpha U2``: eq. 19 up to the sign, which in the chapter
  corresponds to the opposite (clockwise) sense of the drive directions.
* ``U1 = U2 = U3 = U`` gives ``x_dd = y_dd = 0`` and ``J th_dd + 3 beta L^2 th_dot = 3 alpha L U``.
  The chapter's eq. 22-24 drop the factor alpha (``3 L U1``); it is kept here.
"""

from __future__ import annotations

import math

import numpy as np

from omni_kinematics.geometry import (
    RobotParams,
    Vector3,
    wheel_angles,
    wheel_matrix,
    wrap_angle,
)

_MAX_SUBSTEP = 1e-3  # s; RK4 substep bound, well below the 0.2 s and 0.6 s time constants
_COS = tuple(math.cos(a) for a in wheel_angles())
_SIN = tuple(math.sin(a) for a in wheel_angles())


def force_matrix(theta: float, L: float) -> np.ndarray:
    """``P(theta)`` of eq. 16, mapping wheel forces to ``[F_x, F_y, torque]``; ``P = W^T``."""
    return wheel_matrix(theta, L).T


class OmniDynamics:
    """Eq. 15 integrated with RK4; the state is the field-frame pose and twist.

    Voltages are held constant over :meth:`step` (zero-order hold) and clipped to ``+-u_max``.
    ``theta`` is kept in [-pi, pi) by :func:`wrap_angle`.
    """

    def __init__(
        self,
        params: RobotParams,
        x: float = 0.0,
        y: float = 0.0,
        theta: float = 0.0,
        *,
        vx: float = 0.0,
        vy: float = 0.0,
        omega: float = 0.0,
    ) -> None:
        values = (x, y, theta, vx, vy, omega)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"OmniDynamics: initial state {values!r} must be finite")
        self.params = params
        self.x, self.y, self.vx, self.vy, self.omega = x, y, vx, vy, omega
        self.theta = wrap_angle(theta)

    @property
    def state(self) -> np.ndarray:
        """``[x, y, theta, vx, vy, omega]`` in the field frame, shape (6,)."""
        return np.array([self.x, self.y, self.theta, self.vx, self.vy, self.omega])

    def _clip(self, u: Vector3) -> tuple[float, float, float]:
        if len(u) != 3:
            raise ValueError(f"OmniDynamics: {len(u)} voltages given; 3 are needed")
        if not all(math.isfinite(v) for v in u):
            raise ValueError(f"OmniDynamics: voltages {tuple(u)!r} must be finite (V)")
        lim = self.params.u_max
        u1, u2, u3 = (min(max(float(v), -lim), lim) for v in u)
        return (u1, u2, u3)

    def wheel_ground_speeds(self) -> np.ndarray:
        """Wheel ground speeds along the drive directions, ``V = W S_dot``, m/s, shape (3,)."""
        return wheel_matrix(self.theta, self.params.L) @ np.array([self.vx, self.vy, self.omega])

    def wheel_forces(self, u: Vector3) -> np.ndarray:
        """Motor forces ``f = alpha clip(U) - beta V`` (eq. 14) at the current state, N, (3,)."""
        return self.params.alpha * np.array(self._clip(u)) - self.params.beta * (
            self.wheel_ground_speeds()
        )

    def acceleration(self, u: Vector3) -> np.ndarray:
        """``[x_dd, y_dd, theta_dd]`` of eq. 15 at the current state for voltages ``u``."""
        _, _, _, ax, ay, aw = self._deriv(self.theta, self.vx, self.vy, self.omega, self._clip(u))
        return np.array([ax, ay, aw])

    def _deriv(
        self, th: float, vx: float, vy: float, w: float, u: tuple[float, float, float]
    ) -> tuple[float, float, float, float, float, float]:
        # Eq. 15 with P U expanded through cos/sin(theta + a_i) = rotations of constant vectors.
        p = self.params
        a = _COS[0] * u[0] + _COS[1] * u[1] + _COS[2] * u[2]
        b = _SIN[0] * u[0] + _SIN[1] * u[1] + _SIN[2] * u[2]
        c, s = math.cos(th), math.sin(th)
        k = 1.5 * p.beta
        ax = (-p.alpha * (s * a + c * b) - k * vx) / p.m
        ay = (p.alpha * (c * a - s * b) - k * vy) / p.m
        aw = (p.alpha * p.L * (u[0] + u[1] + u[2]) - 2.0 * k * p.L * p.L * w) / p.J
        return (vx, vy, w, ax, ay, aw)

    def step(self, u: Vector3, dt: float) -> None:
        """Advance by ``dt`` seconds with voltages ``u`` (V) held, RK4 with substeps <= 1 ms.

        Raises ValueError (state unchanged) for a non-finite voltage, a wrong count or a
        non-finite or negative ``dt``; ``dt = 0`` does nothing.
        """
        uc = self._clip(u)
        if not math.isfinite(dt) or dt < 0.0:
            raise ValueError(f"OmniDynamics.step: dt = {dt!r} s must be finite and >= 0")
        if dt == 0.0:
            return
        n = max(1, math.ceil(dt / _MAX_SUBSTEP - 1e-9))  # -1e-9: k ms must not become k + 1 steps
        h = dt / n
        x, y, th, vx, vy, w = self.x, self.y, self.theta, self.vx, self.vy, self.omega
        f = self._deriv
        for _ in range(n):
            k1 = f(th, vx, vy, w, uc)
            k2 = f(th + 0.5 * h * k1[2], vx + 0.5 * h * k1[3], vy + 0.5 * h * k1[4],
                   w + 0.5 * h * k1[5], uc)
            k3 = f(th + 0.5 * h * k2[2], vx + 0.5 * h * k2[3], vy + 0.5 * h * k2[4],
                   w + 0.5 * h * k2[5], uc)
            k4 = f(th + h * k3[2], vx + h * k3[3], vy + h * k3[4], w + h * k3[5], uc)
            g = h / 6.0
            x += g * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            y += g * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            th += g * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            vx += g * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
            vy += g * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
            w += g * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
        self.x, self.y, self.theta = x, y, wrap_angle(th)
        self.vx, self.vy, self.omega = vx, vy, w
