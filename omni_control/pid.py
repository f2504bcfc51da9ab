"""PID position and PD heading controllers (chapter section 4, eq. 18, 26, 28-29).

Plain floats, one instance per controlled axis, no numpy: a control step must stay cheap.

``PID`` is eq. 18, ``H(s) = K_p + K_I / s + K_D s``, discretised at the caller's ``dt``:

* **Derivative on measurement, filtered.** The D term is ``K_D (ref_rate - y_dot_f)``, where
  ``y_dot_f`` is the measurement passed through ``s / (tau s + 1)`` (backward Euler:
  ``d_k = (tau d_{k-1} + y_k - y_{k-1}) / (tau + dt)``), and ``ref_rate`` is the reference's own
  rate, given by the caller (the goal knows it analytically). A step in the reference therefore
  causes no derivative kick, and a moving reference is not braked by the D term.
* **Anti-windup by conditional integration.** The integral (kept in volts, ``I = sum K_I e dt``) is
  not advanced while the output is saturated, by this controller's own ``limit`` or downstream
  (``saturated=True`` from the motor mixer), and the error would drive it further into saturation.
  It is also clamped to ``+-i_limit``.

``HeadingPD`` is eq. 28-29, the same law with ``K_I = 0`` on the wrapped angle error, so the error
from 179 deg to -179 deg is 2 deg, not -358 deg.
"""

from __future__ import annotations

import math

from omni_kinematics.geometry import wrap_angle
from omni_runtime.config import check_range


class PID:
    """Eq. 18 on one axis: ``u = K_p e + I + K_D (ref_rate - y_dot_f)``, ``e = ref - y``.

    Gains are in output units per measured unit (V/m, V/(m s), V s/m for position); ``tau`` is the
    derivative filter time constant in s (0: plain difference); ``limit`` bounds the output and
    ``i_limit`` the integral, both in output units.
    """

    __slots__ = ("_i", "_last", "_rate", "i_limit", "kd", "ki", "kp", "limit", "tau")

    def __init__(self, kp: float, ki: float = 0.0, kd: float = 0.0, *, tau: float = 0.0,
                 limit: float = math.inf, i_limit: float = math.inf) -> None:
        owner = type(self).__name__
        self.kp, self.ki, self.kd, self.tau = (
            check_range(owner, n, v) for n, v in (("kp", kp), ("ki", ki), ("kd", kd), ("tau", tau))
        )
        self.limit = check_range(owner, "limit", limit, lo_open=True, allow_inf=True)
        self.i_limit = check_range(owner, "i_limit", i_limit, allow_inf=True)
        self._i = 0.0
        self._rate = 0.0
        self._last: float | None = None

    def reset(self) -> None:
        """Forget the integral, the filtered rate and the last measurement."""
        self._i = 0.0
        self._rate = 0.0
        self._last = None

    @property
    def integral(self) -> float:
        """The integral term ``I``, output units."""
        return self._i

    @property
    def rate(self) -> float:
        """The filtered measurement rate ``y_dot_f``, measured units per s."""
        return self._rate

    def _error(self, ref: float, meas: float) -> float:
        return ref - meas

    def step(self, ref: float, meas: float, dt: float, ref_rate: float = 0.0,
             saturated: bool = False) -> float:
        """Advance by ``dt`` s and return the output, within ``+-limit``.

        On the first call after :meth:`reset`, or with ``dt <= 0``, nothing is integrated or
        differentiated (the previous filtered rate is used). Inputs must be finite (the caller
        checks); ``saturated`` tells that the output is being cut downstream.
        """
        e = self._error(ref, meas)
        last = self._last
        if last is not None and dt > 0.0:
            self._rate = (self.tau * self._rate + self._error(meas, last)) / (self.tau + dt)
        self._last = meas
        p_d = self.kp * e + self.kd * (ref_rate - self._rate)
        i = self._i
        if last is not None and dt > 0.0 and self.ki > 0.0:
            i_new = min(max(i + self.ki * e * dt, -self.i_limit), self.i_limit)
            u_new = p_d + i_new
            # Conditional integration: freeze while saturated and the error pushes further out.
            if not ((saturated or abs(u_new) > self.limit) and e * u_new > 0.0):
                i = i_new
            self._i = i
        u = p_d + i
        return min(max(u, -self.limit), self.limit)


class HeadingPD(PID):
    """Eq. 28-29: ``w = K_p e_D + K_D (ref_rate - theta_dot_f)``, ``e_D = wrap(Delta - delta)``.

    Gains in V/rad and V s/rad; ``limit`` is the chapter's +-10 V on the orientation output.
    """

    __slots__ = ()

    def __init__(self, kp: float, kd: float = 0.0, *, tau: float = 0.0,
                 limit: float = 10.0) -> None:
        super().__init__(kp, 0.0, kd, tau=tau, limit=limit)

    def _error(self, ref: float, meas: float) -> float:
        return wrap_angle(ref - meas)
